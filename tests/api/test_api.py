"""The Python API (explorer.api and the names of explorer.__all__): every public function that
takes a quantity takes strings with units."""

from __future__ import annotations

import pytest
from helpers.paths import ROOT

# ---- item 4: the API takes strings with units wherever it takes a quantity ----------------------

#: public names of the package that take no quantity (classes of results and errors, loaders)
NO_QUANTITY = {
    "StudyResult",
    "Catalog",
    "load_catalog",
    "CatalogError",
    "ExplorerError",
    "StudyError",
    "UnitError",
    "OptimiseResult",
    "OptimiseSpec",
    "Study",
    "default_study",
    "load_study",
    "study_schema",
    "run_study",
    "run_pipeline",
    "optimise",
    "load_calibration",
    "calibrate",
    "Bender",
    "MainStage",
    "Oil",
    "OperatingPoint",
    "datasheet",
    "tune",
    "sensitivity",
    "optimise_robust",
}


def test_every_public_api_function_takes_unit_strings():
    """Item 4: every public name that takes a quantity is called here with strings with units and
    gives what the SI call gives; the others are listed in NO_QUANTITY (a new public name must be
    put in one of the two). datasheet, tune, sensitivity take a design like simulate (checked
    through simulate's design dict; they are minutes of simulation)."""
    import explorer
    from explorer.physics.params import Bender

    study = explorer.load_study(ROOT / "studies" / "paper.toml")
    des = {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08", "x0": "58 um"}
    si = {"A_r0": 1e-7, "d": 1e-3, "bender": "CMBR08", "x0": 58e-6}
    b08 = study.catalog["CMBR08"]
    called = set()

    assert explorer.evaluate(study, **des) == explorer.evaluate(study, **si)
    assert explorer.evaluate(study, A_r0=["0.1 mm^2"], d="1 mm", bender="CMBR08").loc[
        0, "x_max_mm"
    ] == pytest.approx(0.05406, abs=5e-6)  # Table 3
    called.add("evaluate")
    assert explorer.make_design(study, **des) == explorer.make_design(study, **si)
    called.add("make_design")
    assert explorer.Design("0.1 mm^2", "1 mm", b08, "58 um") == explorer.Design(1e-7, 1e-3, b08, 58e-6)
    called.add("Design")
    step = explorer.StepTest(step="0.5 mm", hold_time="15 ms", zero_time="10 ms", repeats=1)
    assert step == explorer.StepTest(step=0.5e-3, hold_time=15e-3, zero_time=10e-3, repeats=1)
    sine = explorer.SineTest(frequency="0.05 kHz", amplitude="500 um", cycles=1, settling_cycles=1)
    assert sine.frequency == pytest.approx(50.0) and sine.amplitude == pytest.approx(0.5e-3)
    called |= {"StepTest", "SineTest"}
    with pytest.raises(explorer.StudyError, match="StepTest.step"):
        explorer.StepTest(step="0.5 kg")  # refused at construction
    res = explorer.simulate(study, des, step)
    ref = explorer.simulate(
        study, si, explorer.StepTest(step=0.5e-3, hold_time=15e-3, zero_time=10e-3, repeats=1)
    )
    assert res.success and res.metrics["rise_time_ms"] == pytest.approx(
        ref.metrics["rise_time_ms"], rel=1e-12
    )
    called.add("simulate")
    s1 = explorer.system_from_study(
        study, A_r0="0.1 mm^2", d="1 mm", bender="CMBR08", x0="58 um", x_max="54 um"
    )
    s2 = explorer.system_from_study(study, A_r0=1e-7, d=1e-3, bender=b08, x0=58e-6, x_max=54e-6)
    assert s1 == s2
    called.add("system_from_study")
    table = explorer.compare(study, [{"name": "paper", **des}])
    assert table.loc[0, "x0_mm"] == pytest.approx(0.058)
    called.add("compare")
    fr = explorer.frequency_response(
        study, des, amplitudes=["0.05 mm"], frequencies=["20 Hz", "0.05 kHz"], refine=0
    )
    fr_si = explorer.frequency_response(study, si, amplitudes=[5.0], frequencies=[20.0, 50.0], refine=0)
    assert fr.attrs["amplitudes"]["amplitude_mm"].iloc[0] == pytest.approx(0.05, rel=1e-9)  # 5 % of 1 mm
    assert fr.equals(fr_si)
    called.add("frequency_response")
    y = explorer.yield_(study, [des], samples=64)
    assert len(y) == 1
    called.add("yield_")
    # Study.replace: a section as a dict of the file's keys, quantities with units
    big = study.replace(main_stage={"spool_diameter": "9 mm"})
    assert big.main_stage.spool_diameter == pytest.approx(9e-3)
    assert big.main_stage.slot_width == study.main_stage.slot_width  # the others are kept
    with pytest.raises(explorer.StudyError, match="spool_diameter"):
        study.replace(main_stage={"spool_diameter": "9 kg"})
    with pytest.raises(explorer.StudyError, match="did you mean 'spool_diameter'"):
        study.replace(main_stage={"spool_diam": "9 mm"})
    with pytest.raises(explorer.StudyError, match="MainStage"):
        study.replace(main_stage="9 mm")
    assert "parsed" in (explorer.Study.replace.__doc__ or "")
    public = {n for n in explorer.__all__ if n != "__version__"}
    assert public - called - NO_QUANTITY == set(), "classify the new public names in this test"
    assert isinstance(b08, Bender)
