"""The batch job (explorer.pipeline.run): the optimum confirmed beside the sweep's designs, and the
pool run with early bands equal to the serial run."""

import pandas as pd
import pytest

import explorer
from explorer.pipeline import run_pipeline


@pytest.mark.slow
def test_the_optimum_is_confirmed_too(tmp_path, small_study):
    study = small_study('[optimise]\npoints = 5\n[optimise.requirements]\nqvr_max = "1.2 L/min"\n')
    res = run_pipeline(study, tmp_path / "out", backend="serial", report=False)
    c = res.confirmed
    opt = c[c["source"] == "optimiser"]
    assert len(opt) == 1 and opt["rank"].iloc[0] == 0 and opt["success"].iloc[0]
    assert opt["bender"].iloc[0] == res.optimum.optimum["bender"]
    assert (tmp_path / "out" / "optimum.json").exists() and (tmp_path / "out" / "pareto.csv").exists()


def _numeric(frame):
    return frame.drop(columns=[c for c in frame.columns if c.startswith("history_at_")])


@pytest.mark.slow
def test_pool_run_with_early_bands_equals_the_serial_run(tmp_path, small_study_text):
    """With bands, the loky run starts the pool at once, runs the confirmation and then the bands
    of the sweep's designs in the background while this process runs the optimiser, the
    optimum's runs and its band (run.py's early path): the confirmed table and every band equal
    the serial run's, value for value."""
    # 64 sample points: 2 sweep designs and a reference x 2 tests x 64 = 384 band runs, three
    # batches of STOP_CHUNK in the pool; the optimum's band runs here
    text = (
        small_study_text.replace("[unknowns]\nenabled = false\n", "[unknowns]\nsamples = 64\n")
        + '[optimise]\nobjective = "stroke_margin"\npoints = 5\n[execution]\nmin_parallel = 0\n'
        + '[[reference_designs]]\nname = "paper"\nA_r0 = "0.1 mm^2"\nd = "1 mm"\nbender = "CMBR08"\n'
    )
    p = tmp_path / "bands.toml"
    p.write_text(text)
    study = explorer.load_study(p)
    out = {}
    for backend in ("serial", "loky"):
        run_pipeline(study, tmp_path / backend, backend=backend, jobs=2, report=False, progress=False)
        out[backend] = (
            _numeric(pd.read_csv(tmp_path / backend / "confirmed.csv")),
            pd.read_csv(tmp_path / backend / "bands.csv"),
        )
    assert {0, -1} <= set(out["loky"][1]["rank"])  # the optimum's band (run here) and the reference's
    pd.testing.assert_frame_equal(out["serial"][0], out["loky"][0])
    pd.testing.assert_frame_equal(out["serial"][1], out["loky"][1])
