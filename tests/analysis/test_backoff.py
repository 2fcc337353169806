"""The robust objective of the optimiser (explorer.analysis.optimise.backoff): tolerance
back-off of the constraints."""

from __future__ import annotations

import pytest
from helpers.paths import PAPER


def _paper_dict():
    import tomllib

    d = tomllib.loads(PAPER.read_text())
    d.pop("reference_designs", None)
    d["optimise"]["points"] = 2  # the front is not under test here: the optimum is exact
    return d


@pytest.mark.slow
def test_robust_objective_backs_the_constraints_off_by_their_spread():
    from explorer.analysis.optimise.backoff import BACKOFF_TOL, optimise_robust
    from explorer.inputs.study import study_from_dict

    d = _paper_dict()
    d["optimise"]["requirements"] = {"qvr_max": "1.3 L/min", "benders": ["CMBR08"]}
    d["tolerances"] = {"L_max": {"rel_sd": 0.05}, "F_b_max": {"rel_sd": 0.05}, "k_rb": {"rel_sd": 0.05}}
    r = optimise_robust(study_from_dict(d, str(PAPER), PAPER.parent), "min_qvr")
    assert r.feasible, r.message
    o = r.optimum
    # the least pilot flow at which the margins survive the tolerances: its 5th percentiles hold
    assert o["stroke_margin_p05_um"] >= -BACKOFF_TOL * 1e6 and o["force_margin_p05_N"] >= -0.1
    assert o["backoff_stroke_um"] > 0 and o["qvr_max_lpm"] <= 1.3
    # with the default 10 % bender spreads and the paper's 1.2 L/min no bender keeps its margin
    d = _paper_dict()
    d["optimise"]["requirements"]["benders"] = ["CMBR08"]
    strict = optimise_robust(study_from_dict(d, str(PAPER), PAPER.parent))
    assert not strict.feasible and "misses stroke_margin" in strict.message
