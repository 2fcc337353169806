"""Robust ranking under tolerances, and a confirmation budget spent on distinct designs.

1. :func:`robust_table` adds to a ranked design table (one row per feasible design, display
   units) the tolerance analysis of :mod:`explorer.analysis.robust.tolerances`: ``yield``, ``yield_se`` (its
   sampling standard error), ``stroke_margin_p05_um``, ``force_margin_p05_N`` and the fraction
   of samples failing each constraint (``fail_<c>``) or failing it alone (``only_<c>``).
2. :func:`robust_rank`: the designs whose yield meets ``min_yield`` are *eligible*; when none
   is, the designs of highest yield are (every design within two standard errors of the best
   yield, the sampling resolution) and ``RobustRanking.met`` is False. Among the eligible
   designs, Pareto layers on (nominal (q_v,r)_max lower, 5th-percentile stroke margin higher):
   ``robust_rank`` 1 is the front.
3. :func:`select_distinct`: ``k`` designs for the full model, spread across benders and along
   the front: first the knee of the robust front, then the knee of each other eligible bender's
   own front, then greedy: each next design the one of lowest robust Pareto layer among those at
   least ``min_separation`` from every design already chosen (ties: the farthest, i.e. maximin). Distance: Euclidean in (A_r0, d, x0), each normalised by its
   range over the eligible designs (the design space's when it has one value), plus 1 for a
   different bender, so two benders are always distinct and two neighbouring grid points
   (1/140 of the range apart on the paper's grid) never are at the default separation 0.05.

The knee of a front: the point farthest from the straight line through its two ends, both
objectives normalised by their range over the front (a standard choice, e.g. Das 1999,
"On characterizing the 'knee' of the Pareto curve"); with fewer than three front points, the
one of largest 5th-percentile stroke margin.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from explorer.analysis.designs.point import Design, make_design
from explorer.analysis.robust.tolerances import (
    TOL_CONSTRAINTS,
    Tolerances,
    draw_samples,
    null_leakage_samples,
    study_tolerances,
    yield_arrays,
    yield_attribution,
)
from explorer.analysis.survey.ranking import design_table, pareto_rank
from explorer.core.units import DISPLAY_FACTOR
from explorer.physics.constraints import BOUC_WEN_DEFAULTS, remnant_voltage
from explorer.physics.unknowns import DEFAULT_UNKNOWNS

__all__ = [
    "robust_table",
    "robust_rank",
    "RobustRanking",
    "select_distinct",
    "design_distance",
    "attribute",
    "robust_selection",
    "RobustResult",
    "remnant_band",
    "pairwise_min_distance",
    "yield_",
    "DEFAULT_MIN_YIELD",
    "DEFAULT_MIN_SEPARATION",
    "ROBUST_COLUMNS",
]

F = DISPLAY_FACTOR

#: [ranking] min_yield default: 99 % of built valves meet every constraint
DEFAULT_MIN_YIELD = 0.99
#: [ranking] min_separation default, in normalised design-space units (see module docstring)
DEFAULT_MIN_SEPARATION = 0.05

#: columns :func:`robust_table` adds
ROBUST_COLUMNS = [
    "yield",
    "yield_se",
    "stroke_margin_p05_um",
    "force_margin_p05_N",
    *[f"fail_{c}" for c in TOL_CONSTRAINTS],
    *[f"only_{c}" for c in TOL_CONSTRAINTS],
]


def _design_arrays(table, benders):
    names = [b.name for b in benders]
    index = {n: i for i, n in enumerate(names)}
    bi = table["bender"].map(index).to_numpy(dtype=np.int64)
    return (
        table["A_r0_mm2"].to_numpy(dtype=float) / F["mm2"],
        table["d_mm"].to_numpy(dtype=float) / F["mm"],
        bi,
        table["x0_mm"].to_numpy(dtype=float) / F["mm"],
    )


def remnant_band(unknowns=DEFAULT_UNKNOWNS) -> tuple[float, float]:
    """The smallest and largest hysteresis remnant |n| [V] that eq (24) leaves after the tests'
    largest drive (BOUC_WEN_DEFAULTS: three 0 -> 100 V -> 0 swings) over the ranges the study's
    unknowns give the Bouc-Wen coefficients (alpha*d_v, beta, delta; the corners of the box,
    where the remnant is monotone in each), each taking its default where it is not unknown.

    The paper does not print these coefficients; the yield's null-leakage check depends on the
    remnant they give, so the yield is reported over this band too (:func:`robust_table`)."""
    ranges = {"bw_dv": "alpha_dv", "bw_beta": "beta", "bw_delta": "delta"}
    box = {arg: [BOUC_WEN_DEFAULTS[arg]] for arg in ranges.values()}
    for u in unknowns:
        if u.name in ranges:
            box[ranges[u.name]] = [u.low, u.high]
    vals = [  # remnant_voltage: eq (24) integrated once per corner, cached (a run asks ~50 times)
        remnant_voltage(a, b, c, BOUC_WEN_DEFAULTS["V_swing"], BOUC_WEN_DEFAULTS["cycles"])
        for a in box["alpha_dv"]
        for b in box["beta"]
        for c in box["delta"]
    ]
    return float(min(vals)), float(max(vals))


def robust_table(
    stage, benders, table, tol: Tolerances, *, fail_safe: bool, samples=None, remnant_max: float | None = None
):
    """``table`` (design-table columns: bender, A_r0_mm2, d_mm, x0_mm) with the yield columns
    of :data:`ROBUST_COLUMNS` added, every row through the same samples.

    ``yield`` checks the null leakage after motion with the stage's declared remnant
    (``stage.remnant_voltage``); when the null leakage is checked, ``yield_no_remnant`` (no
    hysteresis remnant) and ``yield_remnant_max`` (the remnant ``remnant_max`` [V], default the
    top of :func:`remnant_band`) say how much of it the unprinted hysteresis decides."""
    A, d, bi, x0 = _design_arrays(table, benders)
    o = yield_arrays(stage, benders, A, d, bi, x0, tol, fail_safe=fail_safe, samples=samples)
    S = o["n_samples"][0] if len(A) else tol.n_samples
    y = o["yield"]
    band = {}
    if tol.q_null_max is not None and len(A):
        rmax = remnant_band()[1] if remnant_max is None else float(remnant_max)
        for key, v in (("yield_no_remnant", 0.0), ("yield_remnant_max", rmax)):
            st = dataclasses.replace(stage, remnant_voltage=v)
            band[key] = yield_arrays(
                st, benders, A, d, bi, x0, tol, fail_safe=fail_safe, samples=samples, stats=False
            )["yield"]
        band["remnant_max_V"] = np.full(len(A), rmax)
        band["remnant_V"] = np.full(len(A), abs(float(stage.remnant_voltage)))
    cols = {
        "yield": y,
        "yield_se": np.sqrt(y * (1.0 - y) / S),
        **band,
        "stroke_margin_p05_um": o["stroke_margin_p05"] * F["um"],
        "force_margin_p05_N": o["force_margin_p05"],
    }
    for c in TOL_CONSTRAINTS:
        cols[f"fail_{c}"] = o[f"fail_{c}"]
        cols[f"only_{c}"] = o[f"only_{c}"]
    out = table.copy()
    for k, v in cols.items():
        out[k] = v
    return out


def attribute(stage, benders, table, tol: Tolerances, *, fail_safe: bool, samples=None):
    """For a few rows (the candidates): ``q_null_p95_lpm`` (95th percentile of the null leakage
    per valve, through :func:`explorer.physics.constraints.evaluate_arrays`), ``yield_without_<p>`` for each
    varying input p, and ``worst_tolerance`` (the input whose spread costs most yield)."""
    A, d, bi, x0 = _design_arrays(table, benders)
    out = table.copy()
    if not len(out):
        out["q_null_p95_lpm"] = []
        out["worst_tolerance"] = []
        return out
    out["q_null_p95_lpm"] = (
        null_leakage_samples(stage, benders, A, d, bi, x0, tol, samples=samples) * F["lpm"]
    )
    att = yield_attribution(stage, benders, A, d, bi, x0, tol, fail_safe=fail_safe, samples=samples)
    for p, v in att["without"].items():
        out[f"yield_without_{p}"] = v
    out["worst_tolerance"] = att["worst"]
    return out


@dataclass
class RobustRanking:
    """What :func:`robust_rank` returns."""

    table: object  # the eligible designs, best first, with robust_rank
    met: bool  # some design meets min_yield
    min_yield: float
    best_yield: float
    n_meeting: int  # designs meeting min_yield
    n_designs: int  # designs examined

    def summary(self) -> str:
        if self.met:
            return (
                f"{self.n_meeting} of {self.n_designs} feasible designs meet the yield of "
                f"{self.min_yield:.3g}; ranked on (nominal pilot flow, 5th-percentile stroke margin)"
            )
        return (
            f"no design meets the yield of {self.min_yield:.3g} (best {self.best_yield:.3g} of "
            f"{self.n_designs} feasible designs); the {len(self.table)} designs of highest yield are ranked"
        )


def robust_rank(table, min_yield: float = DEFAULT_MIN_YIELD) -> RobustRanking:
    """Eligible designs (see module docstring) with ``robust_rank`` (Pareto layer on nominal
    qvr_max and 5th-percentile stroke margin), ordered by layer, then qvr_max, then margin."""
    n = len(table)
    if n == 0:
        return RobustRanking(
            table.assign(robust_rank=np.empty(0, dtype=np.int64)), False, min_yield, float("nan"), 0, 0
        )
    y = table["yield"].to_numpy()
    meets = y >= min_yield
    best = float(y.max())
    if meets.any():
        mask = meets
    else:
        se = float(table["yield_se"].to_numpy()[int(np.argmax(y))])
        mask = y >= best - max(2.0 * se, 1e-12)
    el = table[mask].copy()
    q = el["qvr_max_lpm"].to_numpy()
    m = el["stroke_margin_p05_um"].to_numpy()
    el["robust_rank"] = pareto_rank(q, -m)
    el = el.sort_values(
        ["robust_rank", "qvr_max_lpm", "stroke_margin_p05_um"], ascending=[True, True, False], kind="stable"
    ).reset_index(drop=True)
    return RobustRanking(el, bool(meets.any()), float(min_yield), best, int(meets.sum()), n)


def _normalised(table, spans):
    cols = []
    for name, span in zip(("A_r0_mm2", "d_mm", "x0_mm"), spans):
        v = table[name].to_numpy(dtype=float)
        cols.append(v / span if span > 0 else np.zeros_like(v))
    return np.stack(cols, axis=1)


def _spans(table, design_space_spans=None):
    out = []
    for i, name in enumerate(("A_r0_mm2", "d_mm", "x0_mm")):
        v = table[name].to_numpy(dtype=float)
        span = float(v.max() - v.min()) if len(v) else 0.0
        if span <= 0 and design_space_spans is not None:
            span = float(design_space_spans[i])
        out.append(span)
    return out


def design_distance(table, i: int, j: int, spans) -> float:
    """Distance of rows i and j of ``table`` in normalised (A_r0, d, x0, bender) space."""
    z = _normalised(table.iloc[[i, j]], spans)
    b = table["bender"].to_numpy()
    return float(np.sqrt(((z[0] - z[1]) ** 2).sum() + (0.0 if b[i] == b[j] else 1.0)))


def pairwise_min_distance(rows, spans) -> float | None:
    """Least :func:`design_distance` between two rows of ``rows`` (None with fewer than two)."""
    n = len(rows)
    if n < 2:
        return None
    return float(min(design_distance(rows, i, j, spans) for i in range(n) for j in range(i + 1, n)))


def _knee(q, m) -> int:
    if len(q) < 3:
        return int(np.argmax(m))
    qn = (q - q.min()) / (np.ptp(q) or 1.0)
    mn = (m - m.min()) / (np.ptp(m) or 1.0)
    i0, i1 = int(np.argmin(qn)), int(np.argmax(qn))
    p0, p1 = np.array([qn[i0], mn[i0]]), np.array([qn[i1], mn[i1]])
    v = p1 - p0
    norm = np.hypot(*v) or 1.0
    dist = np.abs(v[0] * (mn - p0[1]) - v[1] * (qn - p0[0])) / norm
    return int(np.argmax(dist))


def select_distinct(ranked, k: int, min_separation: float = DEFAULT_MIN_SEPARATION, *, spans=None):
    """Row positions (into ``ranked``, the output of :func:`robust_rank`) of at most ``k``
    pairwise-distinct designs, in the order chosen: the knee of the robust front; then, across
    benders, the knee of each other bender's own front (benders in the order of their best
    robust layer); then greedy maximin along the robust layers (see module docstring)."""
    n = len(ranked)
    if n == 0 or k <= 0:
        return []
    spans = _spans(ranked, spans)
    z = _normalised(ranked, spans)
    bender = ranked["bender"].to_numpy()
    layer = ranked["robust_rank"].to_numpy()
    q = ranked["qvr_max_lpm"].to_numpy(dtype=float)
    m = ranked["stroke_margin_p05_um"].to_numpy(dtype=float)
    front = np.flatnonzero(layer == layer.min())
    chosen = [int(front[_knee(q[front], m[front])])]
    order = sorted(
        {b: layer[bender == b].min() for b in set(bender)}.items(), key=lambda kv: (kv[1], str(kv[0]))
    )
    for b, _ in order:
        if len(chosen) >= k:
            break
        if b == bender[chosen[0]]:
            continue
        rows = np.flatnonzero(bender == b)
        own = pareto_rank(q[rows], -m[rows])
        f = rows[own == 1]
        chosen.append(int(f[_knee(q[f], m[f])]))
    dmin = np.full(n, np.inf)
    for c in chosen:
        dmin = np.minimum(dmin, np.sqrt(((z - z[c]) ** 2).sum(axis=1) + (bender != bender[c])))
        dmin[c] = -1.0
    while len(chosen) < k:
        ok = dmin >= min_separation
        if not ok.any():
            break
        cand = np.flatnonzero(ok)
        best_layer = layer[cand].min()
        cand = cand[layer[cand] == best_layer]
        nxt = int(cand[np.argmax(dmin[cand])])
        chosen.append(nxt)
        dmin = np.minimum(dmin, np.sqrt(((z - z[nxt]) ** 2).sum(axis=1) + (bender != bender[nxt])))
        dmin[nxt] = -1.0
    return chosen


# ---- one study through the robust ranking ------------------------------------------------------


@dataclass
class RobustResult:
    """The robust ranking of a study's ranked table, the distinct candidates and the references."""

    ranking: RobustRanking
    candidates: object  # attributed rows of the chosen designs, in the order chosen
    references: object  # attributed reference designs (may be None)
    tolerances: Tolerances
    min_separation: float
    table: object = None  # every input row with the yield columns
    spans: tuple = ()  # the normalisation of the distance (A_r0 mm², d mm, x0 mm)

    def pairwise_min_distance(self) -> float | None:
        """Least distance between two candidates (None with fewer than two)."""
        return pairwise_min_distance(self.candidates, self.spans)

    @property
    def met(self) -> bool:
        return self.ranking.met


def robust_selection(
    stage,
    benders,
    ranked,
    tol: Tolerances,
    *,
    fail_safe: bool,
    k: int,
    min_yield: float = DEFAULT_MIN_YIELD,
    min_separation: float = DEFAULT_MIN_SEPARATION,
    references=None,
    spans=None,
    remnant_max: float | None = None,
) -> RobustResult:
    """Yield of every row of ``ranked``, the robust ranking, ``k`` distinct candidates (attributed)
    and the attributed ``references`` (a design table with a ``name`` column, or None). One set
    of samples for all of them."""
    samples = draw_samples(tol, stage, benders)
    rt = robust_table(
        stage, benders, ranked, tol, fail_safe=fail_safe, samples=samples, remnant_max=remnant_max
    )
    rr = robust_rank(rt, min_yield)
    spans = _spans(rr.table, spans)
    chosen = select_distinct(rr.table, k, min_separation, spans=spans)
    cand = attribute(
        stage,
        benders,
        rr.table.iloc[chosen].reset_index(drop=True),
        tol,
        fail_safe=fail_safe,
        samples=samples,
    )
    refs = None
    if references is not None and len(references):
        refs = attribute(
            stage,
            benders,
            robust_table(
                stage, benders, references, tol, fail_safe=fail_safe, samples=samples, remnant_max=remnant_max
            ),
            tol,
            fail_safe=fail_safe,
            samples=samples,
        )
    return RobustResult(rr, cand, refs, tol, min_separation, rt, tuple(spans))


def yield_(study, designs, *, attribution: bool | None = None, samples: int | None = None):
    """Yield and margin percentiles of ``designs`` under the study's ``[tolerances]``, one row a
    design (display units): the design-table columns, :data:`ROBUST_COLUMNS`, and with
    ``attribution`` (default: for at most 200 designs) ``q_null_p95_lpm``, ``yield_without_<p>``
    and ``worst_tolerance``.

    ``designs``: a pandas DataFrame with ``bender``, ``A_r0_mm2``, ``d_mm`` and optionally
    ``x0_mm`` (missing or NaN: the study's x0 rule), e.g. ``explorer.run_study(study).ranked``;
    or a sequence of :class:`explorer.Design` or of dicts of :func:`explorer.make_design`
    arguments (``{"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"}``).
    """
    tol = study_tolerances(study)
    if samples is not None:
        tol = dataclasses.replace(tol, samples=int(samples))
    stage = study.stage()
    if hasattr(designs, "columns"):
        rows = []
        for _, r in designs.iterrows():
            x0 = r.get("x0_mm")
            x0 = None if x0 is None or not np.isfinite(float(x0)) else float(x0) / F["mm"]
            rows.append(
                make_design(
                    study,
                    A_r0=float(r["A_r0_mm2"]) / F["mm2"],
                    d=float(r["d_mm"]) / F["mm"],
                    bender=r["bender"],
                    x0=x0,
                )
            )
    else:
        rows = [d if isinstance(d, Design) else make_design(study, **d) for d in designs]
    table = design_table(
        stage,
        [d.A_r0 for d in rows],
        [d.d for d in rows],
        [d.bender for d in rows],
        [d.x0 for d in rows],
        fail_safe=study.fail_safe,
    )
    benders = list(study.catalog)
    out = robust_table(stage, benders, table, tol, fail_safe=study.fail_safe)
    if attribution if attribution is not None else len(out) <= 200:
        out = attribute(stage, benders, out, tol, fail_safe=study.fail_safe)
    return out
