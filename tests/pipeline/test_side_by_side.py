"""Named designs side by side (explorer.pipeline.side_by_side, explorer.compare)."""

from __future__ import annotations

import pytest
from helpers.paths import ROOT


def test_compare_named_designs_side_by_side(capsys):
    import explorer

    study = explorer.load_study(ROOT / "studies" / "paper.toml")
    table = explorer.compare(
        study,
        ["paper: A_r0=0.1 mm^2, d=1 mm, bender=CMBR08", "mine: A_r0=0.0875, d=0.8, bender=CMBR08"],
        simulate=True,
    )
    assert list(table["name"]) == ["paper", "mine"]
    assert table.loc[1, "A_r0_mm2"] == pytest.approx(0.0875) and table.loc[1, "d_mm"] == pytest.approx(0.8)
    assert table["success"].all()
    # the paper's full-model 1 mm step: 90 % rise in about 5.6 ms (README, measured)
    assert 4.5 < table.loc[0, "rise_time_ms_at_1mm"] < 7.0
    with pytest.raises(explorer.StudyError, match="unknown key"):
        explorer.compare(study, ["x: A_r0=0.1 mm^2, dd=1 mm, bender=CMBR08"])
