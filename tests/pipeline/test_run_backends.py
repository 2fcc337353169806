"""One scheduling design, every path of it: the run's tables are the same, value for value,
whether the simulations run here (serial), in the loky pool beside this process, or on a dask
LocalCluster; with and without the bands over the unknowns, the optimiser, a reference design and
a datasheet (which runs here while the pool holds the bands, else on the run's backend)."""

import pandas as pd
import pytest
from helpers.study_files import SMALL_GRID

import explorer
from explorer.pipeline import run_pipeline

SMALL = f"""
[study]
name = "backends"
{SMALL_GRID}[tests]
steps = ["1 mm"]
sines = ["50 Hz"]
step_repeats = 1
sine_cycles = 1
sine_settling_cycles = 1
[requirements]
rise_time_ms = "<= 7"
overshoot_pct = "<= 10"
[tuning]
mode = "fixed"
[execution]
min_parallel = 0
"""

BANDS = (
    '[unknowns]\nsamples = 8\n[optimise]\nobjective = "stroke_margin"\npoints = 5\n'
    '[[reference_designs]]\nname = "paper"\nA_r0 = "0.1 mm^2"\nd = "1 mm"\nbender = "CMBR08"\n'
)
NO_BANDS_DATASHEET = (
    "[unknowns]\nenabled = false\n[datasheet]\nfrequencies = [20, 60]\namplitudes = [25]\nrefine = 0\n"
    "cycles = 1\nsettling_cycles = 1\nsteps = [50]\nstep_repeats = 1\nleakage_positions = [0, 50]\n"
    "supply_factors = [1.0]\n"
)

CASES = {"bands, optimiser, reference": BANDS, "no bands, datasheet": NO_BANDS_DATASHEET}


def _numeric(frame: pd.DataFrame) -> pd.DataFrame:
    """The table without its wall-clock columns (the only ones that differ between two runs)."""
    return frame[[c for c in frame.columns if not c.startswith(("wall_s", "time_s"))]]


def _tables(out) -> dict:
    names = ["ranked.csv", "confirmed.csv", "requirements.csv", "bands.csv"]
    return {n: _numeric(pd.read_csv(out / n)) for n in names if (out / n).is_file()}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_serial_loky_and_dask_runs_are_equal(tmp_path, case):
    p = tmp_path / "study.toml"
    p.write_text(SMALL + CASES[case])
    study = explorer.load_study(p)
    got = {}
    for backend in ("serial", "loky", "dask"):
        res = run_pipeline(study, tmp_path / backend, backend=backend, jobs=2, report=False, progress=False)
        assert res.n_failures == 0
        got[backend] = _tables(tmp_path / backend)
        if case == "no bands, datasheet":
            assert any(str(k).startswith("datasheet") for k in res.files)
            assert not res.bands
        else:
            assert {0, -1} <= set(res.bands)  # the optimum's band (run here) and the reference's
    for backend in ("loky", "dask"):
        assert got[backend].keys() == got["serial"].keys()
        for name, table in got["serial"].items():
            pd.testing.assert_frame_equal(table, got[backend][name], obj=f"{backend} {name}")
