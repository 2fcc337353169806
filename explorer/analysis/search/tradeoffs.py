"""The answer of a search: a design that meets the requirements, or exactly what to change.

:func:`answer` reads a :class:`explorer.analysis.search.loop.SearchResult` and returns

* ``status``: ``"meets"`` when a confirmed design passes every requirement on every value the
  search checked (every repeat, at nominal and at the worst case of the ``[unknowns]`` band)
  and its yield is at least ``min_yield`` (when the study states one); else
  ``"no design meets"``;
* ``design``: with ``"meets"``, the design to build: among those that meet, the lowest nominal
  pilot flow (q_v,r)_max (ties: the larger 5th-percentile stroke margin), the rule of
  :mod:`explorer.analysis.robust.recommendation`;
* ``nearest_miss``: otherwise, the confirmed design that needs least to change: the smallest
  total shortfall, each failed requirement's relative to its bound (a NaN, never settled,
  counts 10) plus the yield's relative to ``min_yield`` (then the fewest failures), with each
  failed requirement's worst value, where it comes from (which repeat, the band) and its bound;
* ``trade_offs``: otherwise, one row per relaxation, each COMPUTED from runs made for it:

  - each binding requirement (those the nearest miss fails, and any that alone keeps a
    confirmed design from meeting): its bound moved just far enough (3 significant digits,
    outward) to admit the confirmed design that needs the least of it, checked on that
    design's own runs; the other relaxations that design also needs are in ``together_with``;
  - ``min_yield``: lowered to the yield of the confirmed design that needs least else;
  - the tolerance that costs most yield (the one whose removal raises the yield most, on the
    simplified model through the study's samples): its spread halved, quartered, then removed,
    the yield of every confirmed design recomputed through the simplified model with that
    spread (:class:`YieldModel`), the first spread that admits a design.

  Each row says what is relaxed, from what to what, the design it admits and that design's
  figures; ``checked`` is the re-evaluation of that design against the relaxed requirements
  and yield (True by construction: a guard). A row that admits no design says so
  (``design`` None), with the figures computed.
* ``sentence``: the answer in one sentence (the console's first line after the tables, the
  report's first screen).

:func:`attach_answer` puts it into the recommendation record (``recommendation.json``), and
:func:`exit_status` gives the command line's status.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from explorer.analysis.robust.tolerances import PARAMETERS, draw_samples, study_tolerances, yield_arrays
from explorer.core.errors import EXIT_NO_DESIGN_MEETS, EXIT_OK, EXIT_YIELD_NOT_MET
from explorer.core.units import DISPLAY_FACTOR

__all__ = [
    "answer",
    "attach_answer",
    "exit_status",
    "relax_requirement",
    "relaxed_requirements",
    "YieldModel",
    "MEETS",
    "NO_DESIGN_MEETS",
    "TOLERANCE_STEPS",
]

MEETS, NO_DESIGN_MEETS = "meets", "no design meets"

#: the spread factors tried for the tolerance that costs most yield: halved (selected parts),
#: quartered, removed
TOLERANCE_STEPS = (0.5, 0.25, 0.0)

#: shortfall counted for a value that is NaN (never settled, never reached) in the nearest miss
_NAN_SHORTFALL = 10.0

F = DISPLAY_FACTOR


# ---- yield through the simplified model -------------------------------------------------------


class YieldModel:
    """The yield of designs under the study's ``[tolerances]``, one spread scaled: the same
    samples (:func:`explorer.analysis.robust.tolerances.draw_samples`, the study's seed) and
    the same benders as the robust stage, so that an unscaled yield is the pool's."""

    def __init__(self, stage, benders, tolerances, fail_safe: bool):
        self.stage = stage
        self.benders = list(benders)
        self.tolerances = tolerances
        self.fail_safe = bool(fail_safe)
        self._u = draw_samples(tolerances, stage, self.benders).u

    @classmethod
    def from_study(cls, study, requirements=None) -> YieldModel:
        return cls(study.stage(), list(study.catalog), study_tolerances(study, requirements), study.fail_safe)

    def scaled(self, parameter: str, factor: float):
        """The tolerances with ``parameter``'s spread times ``factor`` (its per-bender ones too)."""
        tol = self.tolerances
        items = tuple(
            dataclasses.replace(t, value=t.value * factor) if t.parameter == parameter else t
            for t in tol.items
        )
        over = tuple(
            (b, dataclasses.replace(t, value=t.value * factor) if t.parameter == parameter else t)
            for b, t in tol.bender_overrides
        )
        return dataclasses.replace(tol, items=items, bender_overrides=over)

    def yields(self, rows, parameter: str | None = None, factor: float = 1.0) -> np.ndarray:
        """Yield of each row (``bender``, ``A_r0_mm2``, ``d_mm``, ``x0_mm``) with ``parameter``'s
        spread times ``factor`` (None: the study's tolerances)."""
        tol = self.tolerances if parameter is None else self.scaled(parameter, factor)
        s = draw_samples(tol, self.stage, self.benders, u=self._u)
        index = {b.name: i for i, b in enumerate(self.benders)}
        return yield_arrays(
            self.stage,
            self.benders,
            rows["A_r0_mm2"].to_numpy(dtype=float) / F["mm2"],
            rows["d_mm"].to_numpy(dtype=float) / F["mm"],
            rows["bender"].map(index).to_numpy(dtype=np.int64),
            rows["x0_mm"].to_numpy(dtype=float) / F["mm"],
            tol,
            fail_safe=self.fail_safe,
            samples=s,
            stats=False,
        )["yield"]

    def spread_text(self, parameter: str, factor: float = 1.0) -> str:
        t = self.scaled(parameter, factor).get(parameter) if factor > 0 else None
        if t is None:
            return "none (at nominal)"
        return t.text()


# ---- relaxations ----------------------------------------------------------------------------


def _round_out(v: float, up: bool, digits: int = 3) -> float:
    """``v`` rounded to ``digits`` significant digits, away from the bound it must pass (up:
    never below v; else never above)."""
    if v == 0 or not math.isfinite(v):
        return v
    q = 10.0 ** (math.floor(math.log10(abs(v))) - digits + 1)
    r = (math.ceil(v / q) if up else math.floor(v / q)) * q
    r = float(f"{r:.{digits + 2}g}")
    while (up and r < v) or (not up and r > v):
        r = r + q if up else r - q
    return r


def relax_requirement(req, values) -> object | None:
    """``req`` with its bound moved just far enough that every value of ``values`` meets it
    (rounded outward to 3 significant digits; the relaxed bound is not strict); None when a
    value is NaN (no bound admits "never settled")."""
    vals = [float(v) for v in values if isinstance(v, (int, float))]
    if not vals or any(not math.isfinite(v) for v in vals):
        return None
    lo, hi = req.min, req.max
    new_lo, new_hi = lo, hi
    if lo is not None and hi is not None and lo == -hi:
        h = max(abs(v) for v in vals)
        if h > hi:
            h = _round_out(h, True)
            new_lo, new_hi = -h, h
    else:
        if hi is not None and max(vals) > hi:
            new_hi = _round_out(max(vals), True)
        if lo is not None and min(vals) < lo:
            new_lo = _round_out(min(vals), False)
    if (new_lo, new_hi) == (lo, hi) and not req.strict:
        return req
    return dataclasses.replace(req, min=new_lo, max=new_hi, strict=False)


def relaxed_requirements(requirements, relaxed: Mapping[str, object]) -> tuple:
    """``requirements`` with those named in ``relaxed`` (name -> relaxed Requirement, or None:
    switched off) replaced or left out."""
    out = (relaxed.get(r.name, r) for r in requirements)
    return tuple(r for r in out if r is not None)


def _yield_of(row, use_yield: bool) -> float:
    if not use_yield:
        return 1.0
    y = row.get("yield", math.nan)
    try:
        y = float(y)
    except (TypeError, ValueError):
        return 0.0
    return y if math.isfinite(y) else 0.0


def _needs(o, requirements, y: float, min_yield):
    """What design ``o`` needs relaxed to meet: (list of relaxations, relaxable). A relaxation:
    kind, name, from, to, amount (the shortfall relative to the bound), requirement (relaxed;
    None: switched off, for a value no bound admits: never settled, never reached)."""
    out, relaxable = [], o.success
    if not o.success:
        return [], False
    for r in requirements:
        obs = o.observations.get(r.name, {})
        if obs and all(r.check(v) for v in obs.values()):
            continue
        rr = relax_requirement(r, obs.values()) if obs else None
        m = o.margin(r)
        amount = -m if math.isfinite(m) else _NAN_SHORTFALL
        out.append(
            {
                "kind": "requirement",
                "name": r.name,
                "from": r.bound(),
                "to": rr.bound() if rr is not None else "off",
                "amount": max(amount, 0.0),
                "requirement": rr,
                "original": r,
            }
        )
    if min_yield is not None and y < min_yield:
        out.append(
            {
                "kind": "min_yield",
                "name": "min_yield",
                "from": f"{min_yield:.3g}",
                "to": f"{math.floor(y * 1000) / 1000:.3g}",
                "amount": (min_yield - y) / min_yield,
                "value": math.floor(y * 1000) / 1000,
            }
        )
    return out, relaxable


# ---- figures --------------------------------------------------------------------------------

_FIGURE_COLUMNS = (
    "rank",
    "bender",
    "A_r0_mm2",
    "d_mm",
    "x0_mm",
    "x_max_mm",
    "qvr_max_lpm",
    "stroke_margin_um",
    "stroke_margin_p05_um",
    "force_margin_N",
    "q_null_lpm",
    "yield",
)


def _num(v):
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(float(v)) else None
    return v


def _figures(row) -> dict:
    return {k: _num(row[k]) for k in _FIGURE_COLUMNS if k in row}


def _label(row) -> str:
    x0 = row.get("x0_mm", math.nan)
    return (
        f"{row.get('bender', '?')}, A_r0 = {float(row['A_r0_mm2']):.4g} mm², d = {float(row['d_mm']):.4g} mm"
        + (f", x0 = {float(x0) * 1e3:.4g} µm" if isinstance(x0, (int, float)) and math.isfinite(x0) else "")
    )


def _values(o, names) -> dict:
    """The worst value of each named requirement and where it comes from."""
    out = {}
    for v in o.verdicts([n for n in names]):
        out[v["requirement"]] = {"value": _num(v["value"]), "where": v["where"], "bound": v["bound"]}
    return out


# ---- the answer -----------------------------------------------------------------------------


def _choose(rows):
    def key(item):
        pos, row = item
        q = row.get("qvr_max_lpm", math.nan)
        m = row.get("stroke_margin_p05_um", math.nan)
        q = float(q) if isinstance(q, (int, float)) and math.isfinite(q) else math.inf
        m = float(m) if isinstance(m, (int, float)) and math.isfinite(m) else -math.inf
        return (q, -m, pos)

    return min(rows, key=key)


def answer(
    result,
    *,
    min_yield: float | None = None,
    yield_model: YieldModel | None = None,
    prefer: int | None = None,
) -> dict:
    """The answer of ``result`` (a :class:`explorer.analysis.search.loop.SearchResult`); see the
    module docstring. ``min_yield``: ``[ranking] min_yield`` as the study states it (None: the
    yield is no requirement of the run); ``yield_model``: for the tolerance row (None: no
    tolerance row); ``prefer``: the design (rank) to name when it is one of those that meet (the
    run's recommendation), instead of the lowest pilot flow."""
    reqs = tuple(result.requirements)
    pool = result.pool
    use_yield = min_yield is not None and pool is not None and "yield" in pool.columns
    if not use_yield:
        min_yield = None
    pos = {int(r): i for i, r in enumerate(pool["rank"])} if pool is not None and len(pool) else {}
    designs = sorted(result.outcomes, key=lambda r: pos.get(r, 0))
    rows = {r: result.row(r) for r in designs}
    ys = {r: _yield_of(rows[r], use_yield) for r in designs}
    band = any(o.band for o in result.outcomes.values())
    search = {
        "rounds": result.n_rounds,
        "designs": len(designs),
        "simulations": int(result.simulations),
        "budget": int(result.budget),
        "stop": result.stop,
        "passing": [int(r) for r in result.passing],
    }
    where_txt = "on every repeat, at nominal" + (" and across the [unknowns] band" if band else "")
    full = [r for r in designs if result.outcomes[r].passes(reqs)]
    search["full_model_passing"] = [int(r) for r in full]
    meeting = [r for r in full if min_yield is None or ys[r] >= min_yield]
    if meeting:
        best = rows[prefer] if prefer in meeting else _choose([(pos[r], rows[r]) for r in meeting])[1]
        r_best = int(best["rank"])
        y_txt = (
            f", with a yield of {ys[r_best]:.1%} (at least {min_yield:.1%})" if min_yield is not None else ""
        )
        sentence = (
            f"{_label(best)} meets every requirement ({len(reqs)} checks) {where_txt}{y_txt}: "
            f"{len(meeting)} of {len(designs)} designs confirmed meet them "
            f"({result.n_rounds} rounds, {result.simulations} simulations)."
        )
        return {
            "status": MEETS,
            "design": _figures(best),
            "meeting": [int(r) for r in meeting],
            "full_model_passing": [int(r) for r in full],
            "nearest_miss": None,
            "trade_offs": [],
            "search": search,
            "sentence": sentence,
        }

    if not designs:
        return {
            "status": NO_DESIGN_MEETS,
            "design": None,
            "meeting": [],
            "full_model_passing": [],
            "nearest_miss": None,
            "trade_offs": [],
            "search": search,
            "sentence": "No design meets the requirements: no design was confirmed with the full model.",
        }

    needs = {r: _needs(result.outcomes[r], reqs, ys[r], min_yield) for r in designs}

    def miss_key(r):  # a design whose simulations failed is the farthest miss
        n, _ = needs[r]
        if not result.outcomes[r].success:
            return (math.inf, 0, pos[r])
        return (sum(x["amount"] for x in n), len(n), pos[r])

    miss = min(designs, key=miss_key)
    miss_needs = needs[miss][0]
    o_miss = result.outcomes[miss]
    failed = [
        {
            "requirement": v["requirement"],
            "value": _num(v["value"]),
            "bound": v["bound"],
            "where": v["where"],
        }
        for v in o_miss.failed(reqs)
    ]
    nearest = {
        "design": _figures(rows[miss]),
        "failed": failed,
        "yield": ys[miss] if use_yield else None,
        "min_yield": min_yield,
        "message": o_miss.message,
    }

    rows_out = []
    relaxable = [r for r in designs if needs[r][1]]
    # binding requirements: the nearest miss's, then any that alone keeps a design from meeting
    binding = [x["name"] for x in miss_needs if x["kind"] == "requirement"]
    for r in relaxable:
        rq = [x["name"] for x in needs[r][0] if x["kind"] == "requirement"]
        if len(rq) == 1 and rq[0] not in binding:
            binding.append(rq[0])
    req_by_name = {q.name: q for q in reqs}
    for name in binding:
        cands = [r for r in relaxable if any(x["name"] == name for x in needs[r][0])]
        if not cands:
            rows_out.append(_empty_row("requirement", name, req_by_name[name].bound(), miss, o_miss, reqs))
            continue

        def key(r, name=name):
            n = needs[r][0]
            own = next(x for x in n if x["name"] == name)
            return (len(n) - 1, own["amount"], pos[r])

        pick = min(cands, key=key)
        rows_out.append(
            _row(name, needs[pick][0], pick, rows[pick], result.outcomes[pick], reqs, ys, min_yield)
        )
    if min_yield is not None and any(x["kind"] == "min_yield" for r in designs for x in needs[r][0]):
        cands = [r for r in relaxable if any(x["kind"] == "min_yield" for x in needs[r][0])]
        if cands:
            pick = min(cands, key=lambda r: (len(needs[r][0]) - 1, -ys[r], pos[r]))
            rows_out.append(
                _row(
                    "min_yield", needs[pick][0], pick, rows[pick], result.outcomes[pick], reqs, ys, min_yield
                )
            )
        if yield_model is not None:
            rows_out.append(
                _tolerance_row(yield_model, result, designs, rows, needs, ys, min_yield, reqs, pos, miss)
            )

    rows_out = _distinct_rows(rows_out)
    first_row = next((t for t in rows_out if t.get("design") is not None), None)
    fail_txt = "; ".join(
        f"{f['requirement']} {_fmt(f['value'])} ({f['where']}) not {f['bound']}" for f in failed[:2]
    )
    if len(failed) > 2:
        fail_txt += f" and {len(failed) - 2} more"
    if use_yield and ys[miss] < min_yield:
        fail_txt += ("; " if fail_txt else "") + f"yield {ys[miss]:.1%} below {min_yield:.1%}"
    sentence = (
        f"No design meets the requirements ({result.n_rounds} rounds, {len(designs)} designs, "
        f"{result.simulations} simulations; {result.stop}): the nearest miss, {_label(rows[miss])}, "
        f"fails {fail_txt or 'a simulation'}"
        + (f"; {first_row['text']}" if first_row is not None else "")
        + "."
    )
    return {
        "status": NO_DESIGN_MEETS,
        "design": None,
        "meeting": [],
        "full_model_passing": [int(r) for r in full],
        "nearest_miss": nearest,
        "trade_offs": rows_out,
        "search": search,
        "sentence": sentence,
    }


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "NaN"
    return f"{v:.4g}"


def _with(others, shown: int = 3) -> str:
    """`` (with a → b, c → d and 4 more)`` for the other relaxations a row's design needs."""
    if not others:
        return ""
    parts = [f"{x['name']} {x['from']} → {x['to']}" for x in others[:shown]]
    more = f" and {len(others) - shown} more" if len(others) > shown else ""
    return " (with " + ", ".join(parts) + more + ")"


def _relaxation_record(x) -> dict:
    return {"relaxes": x["name"], "kind": x["kind"], "from": x["from"], "to": x["to"]}


def _check(o, reqs, needs, y, min_yield, extra_yield=None) -> bool:
    """Re-evaluate design ``o`` against the relaxations ``needs``."""
    relaxed = {x["name"]: x["requirement"] for x in needs if x["kind"] == "requirement"}
    ok = o.passes(relaxed_requirements(reqs, relaxed))
    if min_yield is not None:
        limit = next((x["value"] for x in needs if x["kind"] == "min_yield"), min_yield)
        ok = ok and (y if extra_yield is None else extra_yield) >= limit
    return bool(ok)


def _row(name, needs, r, row, o, reqs, ys, min_yield) -> dict:
    main = next(x for x in needs if x["name"] == name)
    others = [x for x in needs if x["name"] != name]
    names = [x["name"] for x in needs if x["kind"] == "requirement"]
    fig = _figures(row)
    fig["requirements"] = _values(o, [q for q in reqs if q.name in names])
    text = (
        f"{name} {main['from']} → {main['to']} admits {_label(row)}"
        + _with(others)
        + (f", yield {ys[r]:.1%}" if min_yield is not None else "")
    )
    return {
        **_relaxation_record(main),
        "together_with": [_relaxation_record(x) for x in others],
        "relaxed_requirements": [
            x["requirement"].to_record()
            for x in needs
            if x["kind"] == "requirement" and x["requirement"] is not None
        ],
        "removed_requirements": [
            x["name"] for x in needs if x["kind"] == "requirement" and x["requirement"] is None
        ],
        "min_yield_to": next((x["value"] for x in needs if x["kind"] == "min_yield"), None),
        "design": fig,
        "computed_from": f"the full-model runs of design {int(r)} (tuning, tests"
        + (", band" if o.band else "")
        + ")",
        "checked": _check(o, reqs, needs, ys[r], min_yield),
        "text": text,
    }


def _distinct_rows(rows: list[dict]) -> list[dict]:
    """The rows without repeats: two rows admitting the same design by the same relaxations
    (the one relaxed first and those together with it) are one row, the first."""
    seen, out = set(), []
    for t in rows:
        d = t.get("design")
        if d is None or t["kind"] == "tolerance":
            out.append(t)
            continue
        key = (d.get("rank"), frozenset([t["relaxes"], *[x["relaxes"] for x in t["together_with"]]]))
        if key not in seen:
            seen.add(key)
            out.append(t)
    return out


def _empty_row(kind, name, bound, miss, o_miss, reqs) -> dict:
    v = next((v for v in o_miss.verdicts(reqs) if v["requirement"] == name), None)
    return {
        "relaxes": name,
        "kind": kind,
        "from": bound,
        "to": None,
        "together_with": [],
        "relaxed_requirements": [],
        "removed_requirements": [],
        "min_yield_to": None,
        "design": None,
        "computed_from": f"the full-model runs of every confirmed design (nearest miss {int(miss)})",
        "checked": False,
        "text": f"relaxing {name} admits no confirmed design (the nearest miss: "
        + (f"{v['where']} {_fmt(v['value'])}" if v else "no value")
        + "; every confirmed design whose runs failed is left out)",
    }


def _tolerance_row(ym, result, designs, rows, needs, ys, min_yield, reqs, pos, miss) -> dict:
    """The tolerance that costs most yield, its spread relaxed step by step (TOLERANCE_STEPS)."""
    import pandas as pd

    table = pd.DataFrame([rows[r] for r in designs]).reset_index(drop=True)
    active = [p for p in ym.tolerances.active if p in PARAMETERS]
    # which design the tolerance costs: the one the min_yield row would pick, else the nearest miss
    req_only = {r: [x for x in needs[r][0] if x["kind"] == "requirement"] for r in designs}
    ok = [r for r in designs if needs[r][1]]
    focus = min(ok, key=lambda r: (len(req_only[r]), -ys[r], pos[r])) if ok else miss
    fi = designs.index(focus)
    base = ym.yields(table)
    gains = {p: float(ym.yields(table, p, 0.0)[fi] - base[fi]) for p in active}
    if not gains:
        return _no_tolerance_row("no tolerance in force")
    worst = max(gains, key=lambda p: (gains[p], -active.index(p)))
    from_txt = ym.spread_text(worst)
    last = None
    for factor in TOLERANCE_STEPS:
        y_new = ym.yields(table, worst, factor)
        cands = [r for i, r in enumerate(designs) if needs[r][1] and y_new[i] >= min_yield]
        last = (factor, y_new)
        if not cands:
            continue
        pick = min(cands, key=lambda r: (len(req_only[r]), sum(x["amount"] for x in req_only[r]), pos[r]))
        i = designs.index(pick)
        o = result.outcomes[pick]
        fig = _figures(rows[pick])
        fig["yield"] = float(base[i])
        fig["yield_relaxed"] = float(y_new[i])
        names = [x["name"] for x in req_only[pick]]
        fig["requirements"] = _values(o, [q for q in reqs if q.name in names])
        to_txt = ym.spread_text(worst, factor)
        others = req_only[pick]
        return {
            "relaxes": worst,
            "kind": "tolerance",
            "from": from_txt,
            "to": to_txt,
            "factor": factor,
            "meaning": PARAMETERS[worst][1],
            "together_with": [_relaxation_record(x) for x in others],
            "relaxed_requirements": [
                x["requirement"].to_record() for x in others if x["requirement"] is not None
            ],
            "removed_requirements": [x["name"] for x in others if x["requirement"] is None],
            "min_yield_to": None,
            "design": fig,
            "computed_from": f"the yield of every confirmed design through the simplified model with the "
            f"{PARAMETERS[worst][1]} spread {to_txt} ({ym.tolerances.n_samples} samples); the full-model "
            f"runs of design {int(pick)}",
            "checked": _check(o, reqs, others, ys[pick], min_yield, extra_yield=float(y_new[i])),
            "text": f"{PARAMETERS[worst][1]} tolerance {from_txt} → {to_txt} admits {_label(rows[pick])}"
            + _with(others)
            + f", yield {y_new[i]:.1%} (was {base[i]:.1%})",
        }
    factor, y_new = last
    best = int(np.argmax(y_new))
    return {
        "relaxes": worst,
        "kind": "tolerance",
        "from": from_txt,
        "to": ym.spread_text(worst, factor),
        "factor": factor,
        "meaning": PARAMETERS[worst][1],
        "together_with": [],
        "relaxed_requirements": [],
        "removed_requirements": [],
        "min_yield_to": None,
        "design": None,
        "best_yield_relaxed": float(y_new[best]),
        "computed_from": "the yield of every confirmed design through the simplified model",
        "checked": False,
        "text": f"even with no {PARAMETERS[worst][1]} tolerance no confirmed design reaches the yield of "
        f"{min_yield:.1%} (best {y_new[best]:.1%}, {_label(rows[designs[best]])})",
    }


def _no_tolerance_row(why: str) -> dict:
    return {
        "relaxes": "",
        "kind": "tolerance",
        "from": None,
        "to": None,
        "together_with": [],
        "relaxed_requirements": [],
        "removed_requirements": [],
        "min_yield_to": None,
        "design": None,
        "computed_from": "",
        "checked": False,
        "text": why,
    }


def attach_answer(recommendation: dict | None, ans: dict) -> dict:
    """The recommendation record (``recommendation.json``) with the answer: ``status``,
    ``trade_offs``, ``nearest_miss``, ``answer`` (the sentence) and ``search`` (rounds,
    simulations, why it stopped); the sentence first among its ``sentences``."""
    rec = dict(recommendation or {})
    rec["status"] = ans["status"]
    rec["trade_offs"] = list(ans["trade_offs"])
    rec["nearest_miss"] = ans["nearest_miss"]
    rec["answer"] = ans["sentence"]
    rec["search"] = ans["search"]
    if "sentences" in rec:
        rec["sentences"] = [ans["sentence"], *rec["sentences"]]
        rec["text"] = " ".join(rec["sentences"])
    return rec


def exit_status(ans: dict) -> int:
    """The command line's status for a run that completed: :data:`EXIT_OK` when a design
    meets; :data:`EXIT_YIELD_NOT_MET` when some design passes every full-model requirement and
    only the yield is short; else :data:`EXIT_NO_DESIGN_MEETS`."""
    if ans["status"] == MEETS:
        return EXIT_OK
    if ans.get("full_model_passing"):
        return EXIT_YIELD_NOT_MET
    return EXIT_NO_DESIGN_MEETS
