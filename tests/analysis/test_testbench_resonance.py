"""Datasheet honesty on a design with a resonance peak: the bench's assembly fed the exact
response of a second-order system with zeta = 0.19 (the +8.8 dB peak near 189 Hz of the 6 mm
valve's recommended design) in place of simulations. The peak must be flagged with its height
and frequency (against the closed-form peak of a second-order system), the grid refined around
it so that no curve runs backwards between two points, and every missing figure must say why."""

import cmath
import math
from pathlib import Path

import numpy as np
import pytest

from explorer.analysis.bench.testbench import DatasheetSpec, build_datasheet, with_spec
from explorer.analysis.designs.full_model import design_system
from explorer.inputs.study import load_study

ROOT = Path(__file__).resolve().parents[2]

ZETA = 0.19
F_N = 196.0  # Hz: peak at F_N sqrt(1 - 2 zeta^2) = 189 Hz
PEAK_DB = -20 * math.log10(2 * ZETA * math.sqrt(1 - ZETA**2))  # 8.58 dB
F_PEAK = F_N * math.sqrt(1 - 2 * ZETA**2)


def _second_order_runner(jobs):
    out = {}
    for j in jobs:
        if j.kind != "sine":
            out[j.label] = {"success": False, "message": "not simulated in this test", "metrics": {}}
            continue
        s = 2j * math.pi * j.info["frequency"]
        wn = 2 * math.pi * F_N
        g = wn**2 / (s * s + 2 * ZETA * wn * s + wn**2)
        lag = -math.degrees(cmath.phase(g))
        out[j.label] = {
            "success": True,
            "metrics": {
                "amplitude_ratio_db": 20 * math.log10(abs(g)),
                "phase_lag_deg": lag,
                "phase_lag_shift_deg": lag,
            },
        }
    return out


@pytest.fixture(scope="module")
def sheet():
    study = load_study(ROOT / "studies" / "paper.toml")
    system = design_system(study, {"A_r0": 1e-7, "d": 1e-3, "bender": "CMBR08", "x0": "fail-safe"})[2]
    # the grid ends below the -3 dB frequency (about 300 Hz): the -3 dB entry is missing
    spec = with_spec(DatasheetSpec(), f_max_Hz=250.0, n_frequencies=10)
    return build_datasheet(system, spec, _second_order_runner, name="resonant")


def test_the_peak_is_flagged_with_height_and_frequency(sheet):
    res = sheet.summary["resonances"]
    assert len(res) == len(sheet.summary["amplitudes"])
    for a in sheet.summary["amplitudes"]:
        assert a["resonance"]
        assert a["peak_db"] == pytest.approx(PEAK_DB, abs=0.5)
        assert a["peak_Hz"] == pytest.approx(F_PEAK, rel=0.08)
    head = sheet.headline.set_index("figure")
    flags = [f for f in head.index if f.startswith("RESONANCE PEAK")]
    assert len(flags) == len(sheet.summary["amplitudes"])
    assert "Hz" in head.loc[flags[0], "note"]


def test_every_missing_figure_says_why(sheet):
    head = sheet.headline
    missing = head[~np.isfinite(head["value"].astype(float))]
    assert len(missing) > 0
    assert all(isinstance(n, str) and n for n in missing["note"]), missing[["figure", "note"]]
    m3 = head[head["figure"].str.startswith("-3 dB")]["note"].iloc[0]
    assert m3.startswith("never 3 dB below up to 250 Hz: peaks +8.")


def test_no_curve_runs_backwards_between_two_points(sheet):
    fr = sheet.frequency_response
    for _, part in fr.groupby("amplitude_pct"):
        part = part.sort_values("frequency_Hz")
        lag = part["phase_lag_deg"].to_numpy()
        assert np.all(np.diff(lag) >= 0)
        # near the peak the points are close enough that the line between two does not cut it
        r = part["amplitude_ratio_db"].to_numpy()
        assert np.max(r) == pytest.approx(PEAK_DB, abs=0.5)
        assert np.max(np.abs(np.diff(r))) < 4.0
