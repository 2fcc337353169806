"""The grid sweep (explorer.analysis.survey.grid_sweep): the fused kernel against broadcast
evaluation, and a grid beyond memory refused up front."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import explorer
from explorer.analysis.survey.grid_sweep import build_grid, sweep
from explorer.core.errors import StudyError
from explorer.inputs.study import Range
from explorer.physics.constraints import BIT, CONSTRAINTS, evaluate_arrays


@settings(max_examples=30, deadline=None)
@given(
    st.integers(2, 12), st.integers(2, 12), st.sampled_from(["fail-safe", "minimum", "range"]), st.booleans()
)
def test_sweep_kernel_matches_broadcast_evaluation(na, nd, rule, fail_safe):
    """The fused compiled loop gives the same feasible points, margins and violation counts as
    plain numpy broadcasting."""
    study = explorer.default_study()
    x0 = Range(0.0, 80e-6, 3) if rule == "range" else rule
    ds = dataclasses.replace(
        study.design_space, A_r0=Range(0.03e-6, 0.5e-6, na), d=Range(0.3e-3, 2e-3, nd), x0=x0
    )
    s = study.replace(
        design_space=ds, constraints=dataclasses.replace(study.constraints, fail_safe=fail_safe)
    )
    g = build_grid(s)
    A, D, K, B = np.meshgrid(
        g.A_r0, g.d, np.arange(g.x0.shape[0]), np.arange(len(g.bender_names)), indexing="ij"
    )
    X0 = g.x0[K, np.searchsorted(g.d, D), B]
    o = evaluate_arrays(s.stage(), A, D, g.L_max[B], g.F_b_max[B], g.k_rb[B], X0, fail_safe=fail_safe)
    res = sweep(s, points_per_chunk=7)  # tiny chunks: the chunking must not change anything
    for name in CONSTRAINTS:
        assert res.violation_counts[name] == int((o["violated_bits"] & BIT[name] > 0).sum()), name
    np.testing.assert_array_equal(res.feasible_index, np.flatnonzero(o["feasible"].reshape(-1)))
    np.testing.assert_allclose(res.stroke_margin, o["stroke_margin"].reshape(-1)[res.feasible_index])


# --- defect 13: memory of the sweep -----------------------------------------------------------


def test_sweep_refuses_a_grid_beyond_memory_up_front(tmp_path, monkeypatch):
    """Defect 13: the grid-size limit counted points, not memory (A_r0 n = 999000, d n = 333,
    6 benders passed, then failed after 21 s allocating 5.3 GiB). With a budget of 20 MB the
    same rule refuses a 3.6e6-point grid before sweeping it, naming the memory it would need."""
    import explorer.analysis.survey.grid_sweep as sw
    from explorer.analysis.survey.study_survey import run_study

    p = tmp_path / "s.toml"
    p.write_text('[design_space]\nA_r0 = { min = "0.05 mm^2", max = "0.4 mm^2", n = 5000 }\n')
    study = explorer.load_study(p)
    monkeypatch.setattr(sw, "memory_budget", lambda: 20 << 20)
    calls = []
    kernel = "_free_kernel" if study.design_space.x0_free else "_grid_kernel"  # the default x0 is free
    real = getattr(sw, kernel)
    monkeypatch.setattr(sw, kernel, lambda *a: calls.append(len(a[0])) or real(*a))
    with pytest.raises(StudyError) as exc:
        run_study(study)
    msg = str(exc.value)
    assert "[design_space]" in msg and "GiB" in msg and "feasible" in msg and str(p) in msg
    assert len(calls) == 1 and calls[0] < 5000  # only the sample was swept
    monkeypatch.setattr(sw, "memory_budget", lambda: 8 << 30)
    assert run_study(study).summary()["feasible"] > 0  # the same grid runs with the memory
