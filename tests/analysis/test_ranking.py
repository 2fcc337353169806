"""The ranking (explorer.analysis.survey.ranking): Pareto layers against brute force,
deterministic and front first."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import explorer
from explorer.analysis.survey.ranking import pareto_rank


def _brute_rank(f1, f2):
    n = len(f1)
    rank = np.zeros(n, dtype=int)
    left = set(range(n))
    layer = 0
    while left:
        layer += 1
        front = [
            i
            for i in left
            if not any(f1[j] <= f1[i] and f2[j] <= f2[i] and (f1[j] < f1[i] or f2[j] < f2[i]) for j in left)
        ]
        for i in front:
            rank[i] = layer
        left -= set(front)
    return rank


@given(st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6)), min_size=1, max_size=40))
def test_pareto_rank_matches_brute_force(points):
    f1 = np.array([p[0] for p in points], dtype=float)
    f2 = np.array([p[1] for p in points], dtype=float)
    np.testing.assert_array_equal(pareto_rank(f1, f2), _brute_rank(f1, f2))


def test_ranking_is_deterministic_and_front_first():
    study = explorer.load_study("studies/paper.toml")
    r1 = explorer.run_study(study).ranked
    r2 = explorer.run_study(study).ranked
    assert r1.equals(r2)
    assert r1["pareto_rank"].is_monotonic_increasing
    assert r1["feasible"].all() and not r1.isna().any().any()
    front = r1[r1["pareto_rank"] == 1]
    # along the front, more pilot flow buys more stroke margin
    assert front["qvr_max_lpm"].is_monotonic_increasing
    assert front["stroke_margin_um"].is_monotonic_increasing
