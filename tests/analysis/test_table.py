"""Many designs at once (explorer.analysis.designs.table through explorer.evaluate): arrays, a
ranked table and named design strings."""

from __future__ import annotations

import numpy as np
import pytest
from helpers.paths import ROOT

# ---- item 10: evaluate many designs, compare named ones -----------------------------------------


def test_evaluate_takes_arrays_and_a_ranked_table_and_returns_a_dataframe():
    import pandas as pd

    import explorer

    study = explorer.load_study(ROOT / "studies" / "paper.toml")
    one = explorer.evaluate(study, A_r0="0.1 mm^2", d="1 mm", bender="CMBR08")
    many = explorer.evaluate(study, A_r0=np.array([0.1e-6, 0.12e-6]), d=["1 mm", "0.8 mm"], bender="CMBR08")
    assert isinstance(many, pd.DataFrame) and len(many) == 2
    assert many.loc[0, "stroke_margin_um"] == pytest.approx(one["stroke_margin_um"], rel=1e-12)
    # Table 3 of the paper: x_max = 0.05406 mm at A_r0 = 0.1 mm², d = 1 mm
    assert many.loc[0, "x_max_mm"] == pytest.approx(0.05406, abs=5e-6)
    ranked = explorer.run_study(study).ranked.head(7)
    back = explorer.evaluate(study, ranked)
    for col in ("x_max_mm", "qvr_max_lpm", "stroke_margin_um", "force_margin_N"):
        np.testing.assert_allclose(back[col], ranked[col], rtol=1e-9)
    strings = explorer.evaluate(study, ["paper: A_r0=0.1 mm^2, d=1 mm, bender=CMBR08"])
    assert strings.loc[0, "name"] == "paper"
    assert strings.loc[0, "stroke_margin_um"] == pytest.approx(one["stroke_margin_um"], rel=1e-12)
