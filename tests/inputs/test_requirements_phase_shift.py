"""A requirement may bound either phase lag: the first harmonic's or the crossing shift's."""

from pathlib import Path

import pytest

from explorer.core.errors import StudyError
from explorer.inputs.study import load_study
from explorer.inputs.study.requirements import study_requirements

ROOT = Path(__file__).resolve().parents[2]


def _study(tmp_path, line):
    text = (ROOT / "studies" / "paper.toml").read_text()
    text = text.replace('phase_lag_deg_at_50Hz = "<= 45"', f'phase_lag_deg_at_50Hz = "<= 45"\n{line}')
    p = tmp_path / "s.toml"
    p.write_text(text)
    return load_study(p)


def test_phase_lag_shift_can_be_required(tmp_path):
    s = _study(tmp_path, 'phase_lag_shift_deg_at_100Hz = "<= 95"')
    got = {(r.metric, r.test): r.max for r in study_requirements(s) if r.metric.startswith("phase")}
    assert got[("phase_lag_shift_deg", "100Hz")] == 95.0
    assert got[("phase_lag_deg", "50Hz")] == 45.0


def test_a_misspelt_phase_metric_is_refused(tmp_path):
    with pytest.raises(StudyError, match="phase_lag_shft_deg"):
        _study(tmp_path, 'phase_lag_shft_deg = "<= 95"')
