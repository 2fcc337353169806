"""The closed-loop search on a synthetic problem whose 'full model' is a known function
(tests/analysis/_search_problem.py): a pass region the first round, picked by yield, misses."""

from __future__ import annotations

import helpers.search_problem as P
import numpy as np
import pytest

from explorer.analysis.search import Outcome, run_search
from explorer.analysis.search.loop import STOP_BUDGET, STOP_PASSED, _normalised, design_distances


@pytest.fixture(scope="module")
def pool():
    return P.pool()


@pytest.fixture(scope="module")
def found(pool):
    return run_search(pool, P.evaluate, P.REQUIREMENTS, top_k=2, budget=5000, round_size=4, seed=0)


def test_first_round_misses_and_a_later_round_finds(found, pool):
    first = found.rounds[0]
    assert not any(P.passes(r) for _, r in first.designs.iterrows())  # the problem is as meant
    assert found.stop == STOP_PASSED
    assert len(found.passing) >= 2 and found.n_rounds > 1
    for rank in found.passing:  # each passing design passes the known truth, checked independently
        assert P.passes(pool.loc[pool["rank"] == rank].iloc[0])
    # and is no design of the first round
    assert not set(found.passing) & set(first.ranks)


def test_far_fewer_designs_than_the_pool(found, pool):
    # 30 of 1250 designs pass the truth; picking by yield would need ~1000 before the first
    truth = sum(P.passes(r) for _, r in pool.iterrows())
    assert 0 < truth < 60
    assert len(found.outcomes) <= 40


def test_deterministic_under_a_seed(found, pool):
    again = run_search(pool, P.evaluate, P.REQUIREMENTS, top_k=2, budget=5000, round_size=4, seed=0)
    assert [r.ranks for r in again.rounds] == [r.ranks for r in found.rounds]
    for a, b in zip(again.rounds, found.rounds):
        np.testing.assert_array_equal(a.designs["p_meet"].to_numpy(), b.designs["p_meet"].to_numpy())
    assert again.simulations == found.simulations and again.passing == found.passing


def test_order_of_completion_changes_nothing(found, pool):
    other = run_search(pool, P.evaluate_reversed, P.REQUIREMENTS, top_k=2, budget=5000, round_size=4, seed=0)
    assert [r.ranks for r in other.rounds] == [r.ranks for r in found.rounds]
    for a, b in zip(other.rounds, found.rounds):
        np.testing.assert_array_equal(a.designs["p_meet"].to_numpy(), b.designs["p_meet"].to_numpy())


def test_budget_stops_the_search(pool):
    res = run_search(
        pool, P.evaluate, P.REQUIREMENTS, top_k=50, budget=1000, round_size=4, cost_estimate=P.COST
    )
    assert res.stop == STOP_BUDGET
    assert res.simulations <= 1000
    assert res.simulations == sum(o.simulations for o in res.outcomes.values()) == P.COST * len(res.outcomes)
    # a round is shrunk to fit what is left: 1000 = 2 rounds of 4 and one of 2
    assert [len(r.ranks) for r in res.rounds] == [4, 4, 2]


def test_rounds_are_distinct_designs(found, pool):
    Z, b = _normalised(pool)
    pos = {int(r): i for i, r in enumerate(pool["rank"])}
    ranks = [r for rd in found.rounds for r in rd.ranks]
    assert len(set(ranks)) == len(ranks)
    for i, r in enumerate(ranks):
        d = design_distances(Z, b, pos[r])
        for q in ranks[:i]:
            assert d[pos[q]] >= 0.05


def test_first_round_given(pool):
    first = [int(r) for r in pool["rank"].iloc[[10, 200, 700]]]
    res = run_search(pool, P.evaluate, P.REQUIREMENTS, top_k=1, budget=300, round_size=3, first=first)
    assert res.rounds[0].ranks == first


def test_missing_outcome_is_an_error(pool):
    def lossy(rows):
        return P.evaluate(rows)[1:]

    with pytest.raises(ValueError, match="no outcome"):
        run_search(pool, lossy, P.REQUIREMENTS, top_k=1, budget=1000, round_size=2)


def test_failed_simulations_count_as_failures(pool):
    def broken(rows):
        return [Outcome(int(r["rank"]), {}, 7, False, "solver failed") for _, r in rows.iterrows()]

    res = run_search(pool, broken, P.REQUIREMENTS, top_k=1, budget=70, round_size=5)
    assert res.passing == [] and res.simulations == 70 and res.stop == STOP_BUDGET
    assert set(res.table()["status"]) == {"error"}


def test_trees_surrogate_is_deterministic(pool):
    kw = dict(top_k=1, budget=1200, round_size=4, surrogate="trees", seed=3)
    a = run_search(pool, P.evaluate, P.REQUIREMENTS, **kw)
    b = run_search(pool, P.evaluate_reversed, P.REQUIREMENTS, **kw)
    assert [r.ranks for r in a.rounds] == [r.ranks for r in b.rounds]


def test_ranking_in_chunks_is_exact(pool, monkeypatch):
    """Predicting the pool in yield order, chunk by chunk, picks what predicting all of it does."""
    from explorer.analysis.search import loop

    kw = dict(top_k=1, budget=1200, round_size=4, seed=0)
    monkeypatch.setattr(loop, "RANK_CHUNK", 10**9)
    whole = run_search(pool, P.evaluate, P.REQUIREMENTS, **kw)
    monkeypatch.setattr(loop, "RANK_CHUNK", 16)
    chunked = run_search(pool, P.evaluate, P.REQUIREMENTS, **kw)
    assert [r.ranks for r in chunked.rounds] == [r.ranks for r in whole.rounds]
    for a, b in zip(chunked.rounds, whole.rounds):
        np.testing.assert_allclose(a.designs["p_meet"].to_numpy(), b.designs["p_meet"].to_numpy(), rtol=1e-12)
