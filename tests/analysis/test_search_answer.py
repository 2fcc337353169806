"""The answer of a search: "meets" with the design, or "no design meets" with the nearest miss
and trade-off rows, each re-checked here against the synthetic problem's known truth with its
relaxed bounds (tests/analysis/_search_problem.py), and the tolerance row against the yield of
the relaxed study rerun through the robust stage's own code."""

from __future__ import annotations

import dataclasses

import helpers.search_problem as P
import numpy as np
import pandas as pd
import pytest

from explorer.analysis.search import (
    MEETS,
    NO_DESIGN_MEETS,
    YieldModel,
    answer,
    attach_answer,
    exit_status,
    run_search,
)
from explorer.core import errors
from explorer.inputs.study.requirements import Requirement

TIGHT = (dataclasses.replace(P.SETTLING, max=5.0), P.RIPPLE)  # 5 ms: no design of the truth reaches it


@pytest.fixture(scope="module")
def pool():
    return P.pool()


@pytest.fixture(scope="module")
def found(pool):
    return run_search(pool, P.evaluate, P.REQUIREMENTS, top_k=2, budget=5000, round_size=4)


@pytest.fixture(scope="module")
def missed(pool):
    return run_search(pool, P.evaluate, TIGHT, top_k=2, budget=2000, round_size=4)


def _row(pool, rank):
    return pool.loc[pool["rank"] == rank].iloc[0]


def _relaxed(reqs, records, removed=()):
    by = {
        r["requirement"]: Requirement(r["metric"], r["test"], r["max"], r["min"], r["strict"])
        for r in records
    }
    return tuple(by.get(r.name, r) for r in reqs if r.name not in removed)


def test_meets(found, pool):
    a = answer(found, min_yield=0.5)
    assert a["status"] == MEETS and a["trade_offs"] == [] and a["nearest_miss"] is None
    row = _row(pool, a["design"]["rank"])
    assert P.passes(row) and row["yield"] >= 0.5
    # the rule: the lowest pilot flow among the designs that meet
    meets = [_row(pool, r) for r in found.passing if _row(pool, r)["yield"] >= 0.5]
    assert a["design"]["qvr_max_lpm"] == min(r["qvr_max_lpm"] for r in meets)
    s = a["sentence"]
    assert (
        s.startswith(f"{row['bender']}, A_r0 = {row['A_r0_mm2']:.4g} mm²") and "meets every requirement" in s
    )
    assert s.count(".") >= 1 and "\n" not in s
    assert exit_status(a) == errors.EXIT_OK


def test_no_design_meets_rows_recheck(missed, pool):
    a = answer(missed, min_yield=0.8)
    assert a["status"] == NO_DESIGN_MEETS and a["design"] is None
    rows = [t for t in a["trade_offs"] if t["design"] is not None]
    assert rows, a["trade_offs"]
    # every binding requirement of the nearest miss has its own row
    failed = {f["requirement"] for f in a["nearest_miss"]["failed"]}
    assert failed and failed <= {t["relaxes"] for t in a["trade_offs"]}
    for t in rows:
        assert t["checked"]
        row = _row(pool, t["design"]["rank"])
        relaxed = _relaxed(TIGHT, t["relaxed_requirements"], t["removed_requirements"])
        assert P.passes(row, relaxed), t["text"]  # the truth, not the search's own record
        assert not P.passes(row, TIGHT)
        limit = t["min_yield_to"] if t["min_yield_to"] is not None else 0.8
        assert row["yield"] >= limit
        # the relaxed bound is looser than the study's, and the text says from what to what
        assert f"{t['from']} → {t['to']}" in t["text"]
    assert a["sentence"].startswith("No design meets the requirements")
    assert "nearest miss" in a["sentence"] and rows[0]["text"] in a["sentence"]
    assert exit_status(a) == errors.EXIT_NO_DESIGN_MEETS


def test_nearest_miss_values(missed, pool):
    a = answer(missed)
    miss = a["nearest_miss"]
    row = _row(pool, miss["design"]["rank"])
    truth = P.values(row)
    for f in miss["failed"]:
        assert f["value"] == pytest.approx(truth[f["requirement"]])  # the worst repeat's value
        assert f["where"] == ("worst repeat" if f["requirement"] == P.SETTLING.name else "nominal")
    # nothing confirmed is closer: its shortfall is the smallest
    short = lambda r: max(0.0, P.values(r)[P.SETTLING.name] / 5.0 - 1.0)  # noqa: E731
    confirmed = [_row(pool, r) for r in missed.outcomes]
    assert short(row) == pytest.approx(min(short(r) for r in confirmed))


def test_min_yield_row(found, pool):
    a = answer(found, min_yield=0.9)  # the designs that pass the full model have yields near 0.6
    assert a["status"] == NO_DESIGN_MEETS
    (row,) = [t for t in a["trade_offs"] if t["kind"] == "min_yield"]
    assert row["together_with"] == [] and row["checked"]
    d = _row(pool, row["design"]["rank"])
    assert P.passes(d) and d["yield"] >= row["min_yield_to"] and row["min_yield_to"] < 0.9
    # the highest yield among the confirmed designs that pass the truth
    best = max(_row(pool, r)["yield"] for r in found.outcomes if P.passes(_row(pool, r)))
    assert d["yield"] == best
    assert exit_status(a) == errors.EXIT_YIELD_NOT_MET  # only the yield is short


class _FakeYield:
    """Yield rises by 0.5 as the L_max spread goes to 0, by 0.1 for d: an independent law."""

    class tolerances:
        active = ("d", "L_max")
        n_samples = 1024

    @staticmethod
    def law(y, parameter, factor):
        return y + (1.0 - factor) * (0.5 if parameter == "L_max" else 0.1 if parameter == "d" else 0.0)

    def yields(self, rows, parameter=None, factor=1.0):
        return self.law(rows["yield"].to_numpy(dtype=float), parameter, factor)

    def spread_text(self, parameter, factor=1.0):
        return f"sd {10 * factor:g} %"


def test_tolerance_row(found, pool):
    a = answer(found, min_yield=0.9, yield_model=_FakeYield())
    (t,) = [t for t in a["trade_offs"] if t["kind"] == "tolerance"]
    assert t["relaxes"] == "L_max" and t["checked"]
    d = _row(pool, t["design"]["rank"])
    y = _FakeYield.law(d["yield"], "L_max", t["factor"])
    assert y >= 0.9 and t["design"]["yield_relaxed"] == pytest.approx(y)
    # the first step that admits: the one before it does not admit any design passing the truth
    steps = (0.5, 0.25, 0.0)
    k = steps.index(t["factor"])
    passing = [_row(pool, r) for r in found.outcomes if P.passes(_row(pool, r))]
    if k:
        assert all(_FakeYield.law(r["yield"], "L_max", steps[k - 1]) < 0.9 for r in passing)
    assert t["from"] == "sd 10 %" and t["to"] == f"sd {10 * t['factor']:g} %"


def test_yield_model_reruns_the_relaxed_study():
    """The tolerance row's yields are those of the study with the relaxed [tolerances] rerun
    through the robust stage's own yield (explorer.analysis.robust.selection.yield_)."""
    from explorer.analysis.robust.selection import yield_
    from explorer.inputs.study import load_study

    study = load_study(P.ROOT / "studies" / "paper.toml")
    designs = [
        {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"},
        {"A_r0": "0.2 mm^2", "d": "1.2 mm", "bender": "CMBR08"},
        {"A_r0": "0.15 mm^2", "d": "0.8 mm", "bender": "CMBR07"},
    ]
    base = yield_(study, designs, attribution=False)
    ym = YieldModel.from_study(study)
    np.testing.assert_allclose(ym.yields(base), base["yield"].to_numpy(), rtol=0, atol=0)
    half = study.replace(tolerances={"L_max": {"rel_sd": 0.05}})
    rerun = yield_(half, designs, attribution=False)
    assert not np.array_equal(rerun["yield"].to_numpy(), base["yield"].to_numpy())  # the spread matters
    np.testing.assert_allclose(ym.yields(base, "L_max", 0.5), rerun["yield"].to_numpy(), rtol=0, atol=0)
    assert ym.spread_text("L_max") == "sd 10 %" and ym.spread_text("L_max", 0.5) == "sd 5 %"
    assert ym.spread_text("L_max", 0.0) == "none (at nominal)"


def test_attach_answer(missed):
    a = answer(missed)
    rec = attach_answer({"sentences": ["Build X."], "text": "Build X.", "design": {}}, a)
    assert rec["status"] == NO_DESIGN_MEETS and rec["trade_offs"] == a["trade_offs"]
    assert rec["sentences"][0] == a["sentence"] and rec["text"].startswith(a["sentence"])


def test_exit_status_is_its_own():
    assert errors.EXIT_NO_DESIGN_MEETS not in (
        errors.EXIT_OK,
        errors.EXIT_USER_ERROR,
        errors.EXIT_SIMULATIONS_FAILED,
        errors.EXIT_NO_FEASIBLE_DESIGN,
        errors.EXIT_YIELD_NOT_MET,
        errors.EXIT_INTERRUPTED,
    )


def test_nothing_confirmed():
    from explorer.analysis.search import SearchResult

    a = answer(SearchResult(pd.DataFrame({"rank": [1], "bender": ["B1"]}), P.REQUIREMENTS))
    assert a["status"] == NO_DESIGN_MEETS and a["trade_offs"] == []


def test_never_settled_is_switched_off(pool):
    """Every design 'never settles' (NaN), as the paper study's do with the paper's gains: no
    bound admits NaN, so the row switches the requirement off, and its design passes the rest."""

    def never_settles(rows):
        out = []
        for o in P.evaluate(rows):
            obs = dict(o.observations)
            obs[P.SETTLING.name] = {"nominal": float("nan")}
            out.append(dataclasses.replace(o, observations=obs))
        return out

    res = run_search(pool, never_settles, P.REQUIREMENTS, top_k=1, budget=1200, round_size=4)
    a = answer(res)
    assert a["status"] == NO_DESIGN_MEETS
    (t,) = [t for t in a["trade_offs"] if t["relaxes"] == P.SETTLING.name]
    assert t["to"] == "off" and t["removed_requirements"] == [P.SETTLING.name] and t["checked"]
    row = _row(pool, t["design"]["rank"])
    rest = _relaxed(P.REQUIREMENTS, t["relaxed_requirements"], t["removed_requirements"])
    assert rest == (P.RIPPLE,) and P.passes(row, rest)
    assert a["nearest_miss"]["failed"][0]["value"] is None  # NaN, reported as null


def test_failed_simulation_is_no_nearest_miss(pool):
    """A design whose simulations failed is no near miss (it has no value to be near with)."""

    def half_broken(rows):
        out = P.evaluate(rows)
        return [dataclasses.replace(out[0], success=False, observations={}), *out[1:]]

    res = run_search(pool, half_broken, TIGHT, top_k=1, budget=800, round_size=4)
    broken = res.rounds[0].ranks[0]
    assert not res.outcomes[broken].success
    a = answer(res)
    assert a["nearest_miss"]["design"]["rank"] != broken
    assert all((t["design"] or {}).get("rank") != broken for t in a["trade_offs"])
