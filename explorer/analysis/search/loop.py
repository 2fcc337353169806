"""The closed loop: confirm designs in rounds, learn from each round, pick the next.

:func:`run_search` takes the pool of candidate designs (the sweep's ranked table with the
yield columns: one row per design, ``rank`` its id), the requirements in force and a callable
that confirms one round of designs with the full model. Each round:

1. picks up to ``round_size`` distinct designs not confirmed yet: the first round by yield
   (or the caller's ``first`` designs), every later one by the surrogate's predicted probability
   of meeting every requirement times the yield (:mod:`explorer.analysis.search.surrogate`),
   greedily, each at least ``min_separation`` (the distance of
   :mod:`explorer.analysis.robust.selection`) from the designs picked before it in the round and
   from every design confirmed so far, so that the designs that pass are distinct designs;
2. hands them to ``evaluate`` (the pipeline runs the tuning, the tests and the band: serial,
   loky or dask, cached, resumable; the loop does not know), which returns one
   :class:`explorer.analysis.search.outcomes.Outcome` per design, in any order;
3. fits the surrogate on every outcome so far, in the pool's order (so the order in which the
   outcomes arrive changes nothing).

It stops when ``top_k`` designs pass every requirement on every value given (every repeat, at
nominal and at the band's worst case), when the ``budget`` of simulations is spent (a round
is only started when the designs it picks are expected to fit the budget left, at the mean
cost of the designs confirmed so far), after ``max_rounds``, or when no design is left to pick.

Deterministic: the same pool, requirements, settings and outcomes give the same rounds, value
for value (no clock, no unseeded random number; ties go to the earlier pool row). A resumed
run whose ``evaluate`` answers from the cache follows the same path.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from explorer.analysis.search.outcomes import Outcome
from explorer.analysis.search.surrogate import Features, Surrogate

__all__ = [
    "Round",
    "SearchResult",
    "run_search",
    "design_distances",
    "STOP_PASSED",
    "STOP_BUDGET",
    "STOP_ROUNDS",
    "STOP_EXHAUSTED",
]

STOP_PASSED = "top_k designs pass"
STOP_BUDGET = "budget spent"
STOP_ROUNDS = "max_rounds reached"
STOP_EXHAUSTED = "no distinct design left"

#: the probability of meeting every requirement assumed before any outcome is known
PRIOR_PROBABILITY = 0.5


@dataclass(frozen=True)
class Round:
    """One round: its number (1, 2, ...) and the designs it picked, in the order picked (pool
    rows with ``p_meet``, the predicted probability of meeting every requirement when picked,
    and ``score`` = p_meet x yield)."""

    index: int
    designs: pd.DataFrame

    @property
    def ranks(self) -> list[int]:
        return [int(r) for r in self.designs["rank"]]


@dataclass
class SearchResult:
    """What :func:`run_search` did: the rounds, the outcomes (by design id), the designs that
    pass (in the order found), the simulations spent and why it stopped."""

    pool: pd.DataFrame
    requirements: tuple
    rounds: list[Round] = field(default_factory=list)
    outcomes: dict[int, Outcome] = field(default_factory=dict)
    passing: list[int] = field(default_factory=list)
    simulations: int = 0
    stop: str = ""
    top_k: int = 0
    budget: int = 0
    fit_s: list[float] = field(default_factory=list)  # wall time of each surrogate fit and prediction

    @property
    def n_rounds(self) -> int:
        return len(self.rounds)

    def row(self, design: int) -> pd.Series:
        """The pool row of design ``design``."""
        return self.pool.loc[self.pool["rank"] == design].iloc[0]

    def table(self) -> pd.DataFrame:
        """One row per confirmed design, in the order confirmed: round, the design, yield, the
        prediction it was picked on (``p_meet`` and, for the tiny ones, ``log10_p_meet``), ``status`` (pass / fail / error), ``worst_margin``,
        ``failed_requirements`` and ``simulations``."""
        rows = []
        for rd in self.rounds:
            for _, d in rd.designs.iterrows():
                o = self.outcomes[int(d["rank"])]
                margins = o.margins(self.requirements)
                failed = o.failed(self.requirements)
                rows.append(
                    {
                        "round": rd.index,
                        "rank": int(d["rank"]),
                        **{k: d[k] for k in ("bender", "A_r0_mm2", "d_mm", "x0_mm") if k in d},
                        "yield": float(d["yield"]) if "yield" in d else math.nan,
                        "p_meet": float(d["p_meet"]),
                        "log10_p_meet": math.log10(d["p_meet"]) if d["p_meet"] > 0 else -math.inf,
                        "score": float(d["score"]),
                        "status": "error"
                        if not o.success
                        else ("pass" if o.passes(self.requirements) else "fail"),
                        "worst_margin": min(margins) if margins else math.nan,
                        "failed_requirements": "; ".join(
                            f"{v['requirement']} ({v['where']}): {v['value']:.4g} not {v['bound']}"
                            for v in failed
                        ),
                        "simulations": o.simulations,
                    }
                )
        return pd.DataFrame(rows)

    def to_json_dict(self) -> dict:
        """JSON-ready: settings, the rounds (ranks and predictions), every outcome, the stop."""
        return {
            "top_k": self.top_k,
            "budget": self.budget,
            "simulations": self.simulations,
            "stop": self.stop,
            "n_rounds": self.n_rounds,
            "passing": list(self.passing),
            "rounds": [
                {
                    "round": rd.index,
                    "ranks": rd.ranks,
                    "p_meet": [float(v) for v in rd.designs["p_meet"]],
                    "score": [float(v) for v in rd.designs["score"]],
                }
                for rd in self.rounds
            ],
            "outcomes": [self.outcomes[r].to_json_dict() for rd in self.rounds for r in rd.ranks],
        }


# ---- distance -------------------------------------------------------------------------------


def _normalised(pool) -> tuple[np.ndarray, np.ndarray]:
    cols = []
    for name in ("A_r0_mm2", "d_mm", "x0_mm"):
        if name not in pool.columns:
            continue
        v = pool[name].to_numpy(dtype=float)
        fin = v[np.isfinite(v)]
        span = float(np.ptp(fin)) if fin.size else 0.0
        cols.append(np.where(np.isfinite(v), v, 0.0) / span if span > 0 else np.zeros(len(v)))
    Z = np.stack(cols, axis=1) if cols else np.zeros((len(pool), 0))
    b = pool["bender"].to_numpy() if "bender" in pool.columns else np.zeros(len(pool), dtype=object)
    return Z, b


def design_distances(Z: np.ndarray, bender: np.ndarray, i: int) -> np.ndarray:
    """Distance of every pool row to row ``i`` in normalised (A_r0, d, x0, bender) space (each
    normalised by its range over the pool, plus 1 for another bender; as
    :func:`explorer.analysis.robust.selection.design_distance`)."""
    return np.sqrt(((Z - Z[i]) ** 2).sum(axis=1) + (bender != bender[i]))


def _pick(scores, available, n, Z, bender, min_separation):
    """Greedy: the highest score first (ties: the earlier row), each next one the highest
    among rows at least ``min_separation`` from those picked."""
    avail = available.copy()
    chosen = []
    s = np.where(np.isfinite(scores), scores, -np.inf)
    while len(chosen) < n and avail.any():
        i = int(np.argmax(np.where(avail, s, -np.inf)))
        if not avail[i]:
            break
        chosen.append(i)
        avail &= design_distances(Z, bender, i) >= min_separation
        avail[i] = False
    return chosen


# ---- the loop -------------------------------------------------------------------------------


def run_search(
    pool: pd.DataFrame,
    evaluate: Callable[[pd.DataFrame], Iterable[Outcome]],
    requirements,
    *,
    top_k: int,
    budget: int,
    round_size: int,
    max_rounds: int = 20,
    seed: int = 0,
    surrogate: str = "gp",
    min_separation: float = 0.05,
    first: Iterable[int] | None = None,
    cost_estimate: float | None = None,
    features: Iterable[str] | None = None,
    log: Callable[[str], None] | None = None,
    memo: Callable | None = None,
    map_fn: Callable = map,
) -> SearchResult:
    """Search the pool until ``top_k`` designs pass, or the budget is spent (see the module
    docstring).

    Parameters
    ----------
    pool : one row per candidate design: ``rank`` (its id, unique), ``bender``, ``A_r0_mm2``,
        ``d_mm``, ``x0_mm``, optionally ``yield`` (1 when absent; NaN: 0) and the simplified
        model's columns (:data:`explorer.analysis.search.surrogate.FEATURES`). Its order breaks ties.
    evaluate : ``evaluate(rows) -> outcomes``: the full model on the pool rows of one round;
        one :class:`Outcome` per row (``design`` = the row's ``rank``), in any order.
    requirements : the requirements in force (:class:`explorer.inputs.study.requirements.Requirement`).
    top_k, budget, round_size, max_rounds, seed, surrogate : ``[ranking] top_k`` and the
        ``[search]`` settings (:class:`explorer.inputs.study.search.Search`).
    min_separation : ``[ranking] min_separation``.
    first : the ranks of the first round (e.g. the robust stage's distinct candidates);
        default: picked by yield.
    cost_estimate : simulations one design is expected to cost before any is confirmed (e.g.
        ``[tuning] max_simulations`` + tests x (1 + band samples)); default: the first round
        is started whatever it costs.
    log : called with one line per round (progress), or None.
    memo : ``memo(key, fit) -> Surrogate``: where the caller keeps the surrogate fits (``key`` a
        hash of the round's training data and settings; ``fit()`` fits), so that a rerun reads
        them back; None: every fit is made.
    map_fn : ``map_fn(fn, *iterables)``, how a fit's independent models are fitted (``map``, or
        a process pool's map: the same models; the workers are idle between two rounds).
    """
    requirements = tuple(requirements)
    if pool is None or not len(pool):
        return SearchResult(pool, requirements, stop=STOP_EXHAUSTED, top_k=top_k, budget=budget)
    pool = pool.reset_index(drop=True)
    ranks = pool["rank"].to_numpy()
    if len(set(ranks.tolist())) != len(ranks):
        raise ValueError("run_search: the pool's 'rank' column must be unique (a design's id)")
    position = {int(r): i for i, r in enumerate(ranks)}
    yields = np.nan_to_num(pool["yield"].to_numpy(dtype=float), nan=0.0) if "yield" in pool.columns else None
    if yields is None:
        yields = np.ones(len(pool))
    by_yield = np.argsort(-yields, kind="stable")  # the pool by yield (ties: the pool's order)
    feats = Features(pool, None if features is None else list(features))
    X = feats.matrix(pool)
    Z, bender = _normalised(pool)
    tried = np.zeros(len(pool), dtype=bool)
    near = np.ones(len(pool), dtype=bool)  # at least min_separation from every confirmed design
    res = SearchResult(pool, requirements, top_k=int(top_k), budget=int(budget))
    first = [int(r) for r in first] if first is not None else None

    while True:
        if len(res.passing) >= top_k:
            res.stop = STOP_PASSED
            break
        if res.n_rounds >= max_rounds:
            res.stop = STOP_ROUNDS
            break
        left = budget - res.simulations
        n_done = len(res.outcomes)
        per = res.simulations / n_done if n_done else cost_estimate
        n = round_size
        if per is not None and per > 0:
            n = min(n, int(left // per))
        if left <= 0 or n < 1:
            res.stop = STOP_BUDGET
            break
        available = ~tried & near
        t0 = time.perf_counter()
        if res.n_rounds == 0 and first:
            idx = [position[r] for r in first if r in position][:n]
            p = np.full(len(pool), PRIOR_PROBABILITY)
        else:
            model = _fit(res, requirements, X, surrogate, seed, position, memo, map_fn)
            idx, lp = _rank(model, X, yields, by_yield, available, n, Z, bender, min_separation)
            p = np.exp(lp)
        if res.n_rounds:
            res.fit_s.append(time.perf_counter() - t0)
        if not idx:
            res.stop = STOP_EXHAUSTED
            break
        rows = pool.iloc[idx].copy()
        rows["p_meet"] = p[idx]
        rows["score"] = p[idx] * yields[idx]
        rows = rows.reset_index(drop=True)
        got = _collect(evaluate(rows), rows)
        rd = Round(res.n_rounds + 1, rows)
        res.rounds.append(rd)
        for r in rd.ranks:  # in pick order: the order of completion changes nothing
            o = got[r]
            res.outcomes[r] = o
            res.simulations += int(o.simulations)
            i = position[r]
            tried[i] = True
            near &= design_distances(Z, bender, i) >= min_separation
            if o.passes(requirements):
                res.passing.append(r)
        if log is not None:
            n_pass = sum(1 for r in rd.ranks if r in res.passing)
            log(
                f"search round {rd.index}: {len(rd.ranks)} designs, {n_pass} pass; "
                f"{len(res.passing)} of {top_k} passing, {res.simulations} of {budget} simulations"
            )
    return res


def _collect(outcomes: Iterable[Outcome], rows: pd.DataFrame) -> dict[int, Outcome]:
    want = [int(r) for r in rows["rank"]]
    got: dict[int, Outcome] = {}
    for o in outcomes:
        if int(o.design) in want:
            got[int(o.design)] = o
    missing = [r for r in want if r not in got]
    if missing:
        raise ValueError(f"run_search: evaluate returned no outcome for designs {missing}")
    return got


def _fit(res: SearchResult, requirements, X, kind, seed, position, memo=None, map_fn=map) -> Surrogate | None:
    """The surrogate fitted on every outcome so far, in the pool's order (not the arrival's);
    None with fewer than two. ``memo(key, fit)``: the caller's store of fits, keyed by a hash of
    the training data and the settings (None: always fit)."""
    known = sorted(res.outcomes, key=lambda r: position[r])
    if len(known) < 2:
        return None
    idx = [position[r] for r in known]
    M = np.array([res.outcomes[r].margins(requirements) for r in known], dtype=float).reshape(len(known), -1)
    Xk = np.ascontiguousarray(X[idx], dtype=float)

    def fit():
        return Surrogate(kind, seed).fit(Xk, M, map_fn=map_fn)

    if memo is None:
        return fit()
    h = hashlib.sha256(f"{kind}|{seed}|{Xk.shape}|{M.shape}|".encode())
    h.update(Xk.tobytes())
    h.update(np.ascontiguousarray(M).tobytes())
    return memo(h.hexdigest(), fit)


#: pool rows whose probability is predicted at once, in yield order (see :func:`_rank`)
RANK_CHUNK = 2048


def _rank(model, X, yields, by_yield, available, n, Z, bender, min_separation):
    """The round's picks (pool positions) and ln P of every pool row predicted (-inf for the
    others; the prior everywhere without a model).

    The score ln P + ln(yield) of a row is at most ln(yield), since P <= 1. The rows are
    predicted in chunks in yield order; once every pick of the greedy scores at least ln of
    the highest yield not yet predicted, no row left could change a pick, and the picks are
    those of predicting every row (exactly: each step of the greedy takes the largest score
    over the rows still available, and it is among the rows predicted)."""
    N = len(X)
    if model is None:
        lp = np.full(N, np.log(PRIOR_PROBABILITY))
        with np.errstate(divide="ignore"):
            return _pick(lp + np.log(yields), available, n, Z, bender, min_separation), lp
    lp = np.full(N, -np.inf)
    done = np.zeros(N, dtype=bool)
    m = RANK_CHUNK
    while True:
        head = by_yield[:m]
        new = head[available[head] & ~done[head]]
        if new.size:
            lp[new] = model.log_probability(X[new])
        done[head] = True
        with np.errstate(divide="ignore"):
            score = np.where(done & available, lp + np.log(yields), -np.inf)
            bound = np.log(yields[by_yield[m]]) if m < N else -np.inf
        idx = _pick(score, available & done, n, Z, bender, min_separation)
        if m >= N or (len(idx) == n and all(score[i] >= bound for i in idx)):
            return idx, lp
        m *= 2


def outcomes_in_pool_order(res: SearchResult) -> Mapping[int, Outcome]:
    """The outcomes keyed by design, in the pool's order."""
    pos = {int(r): i for i, r in enumerate(res.pool["rank"])}
    return {r: res.outcomes[r] for r in sorted(res.outcomes, key=pos.get)}
