"""One design to build, and why: the recommendation, as data and as sentences built from the
numbers.

The rule (one answer, stated): among the distinct candidates of
:func:`explorer.analysis.robust.selection.select_distinct`, those that pass the full model's requirements when
they were confirmed (all of them when none was confirmed; when none passes, those failing the
fewest checks, and the text says so); among those, the ones that meet ``min_yield``, and of those the lowest nominal
pilot flow (q_v,r)_max (ties: the larger 5th-percentile stroke margin). When no candidate meets
``min_yield`` the highest yield is recommended (ties: the lower pilot flow) with a warning
naming the tolerance whose spread costs most yield and the constraint that fails most often.
The runner-up is the next design by the same order.

"What limits the design" is read from the samples: the binding constraint is the one failing
in most samples; the yield gained by relaxing it away is the fraction of samples in which it
fails alone (``only_<c>``); the worst tolerance is the input whose removal raises the yield
most (:func:`explorer.analysis.robust.tolerances.yield_attribution`).
"""

from __future__ import annotations

import math

from explorer.analysis.designs.drive_remnant import DRIVE_COLUMNS
from explorer.analysis.robust.tolerances import PARAMETERS, TOL_CONSTRAINTS, Tolerances
from explorer.core.columns import DESIGN_CORE_COLUMNS
from explorer.physics.constraints import CONSTRAINT_MEANING

__all__ = ["recommend", "CONSTRAINT_TEXT"]

#: how a constraint reads in a sentence
CONSTRAINT_TEXT = {
    **CONSTRAINT_MEANING,
    "null_leakage": "the null leakage after motion (the floating valve with the hysteresis remnant force)",
}
#: what relaxing a constraint means for a designer
RELAX_TEXT = {
    "operating_point": "a larger fixed orifice",
    "stroke": "a bender with more free stroke or a tighter L_max spread",
    "force": "a bender with more blocking force",
    "meter": "a larger nozzle bore",
    "fail_safe": "more pre-compression, or a stiffer bender with a tighter k_rb spread",
    "null_leakage": "more pre-compression (a seated valve at null), or a larger allowed null leakage",
}


def _f(v, fmt=".3g"):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return format(v, fmt)


def _sig(v, n: int = 3) -> str:
    """``v`` to ``n`` significant figures, never in e-notation for a number a sentence quotes
    (0.0231, 0.629, 12.3, 1230)."""
    v = float(v)
    if not math.isfinite(v):
        return "n/a"
    if v == 0:
        return "0"
    digits = n - 1 - math.floor(math.log10(abs(v)))
    return f"{round(v, digits):.{max(digits, 0)}f}"


def _pct(v, n: int = 3) -> str:
    """A fraction as a percentage to ``n`` significant figures (45.3%, 99.0%, 0.100%)."""
    return f"{_sig(100 * float(v), n)}%"


def _more_less(dv: float, unit: str, what: str, more="more", less="less") -> str:
    """``"0.0231 L/min more pilot flow"`` for a difference, rounded."""
    if dv == 0 or float(_sig(abs(dv), 2)) == 0:
        return f"the same {what}"
    return f"{_sig(abs(dv), 3)} {unit} {more if dv > 0 else less} {what}"


def _yield_tie(a, b) -> float | None:
    """The sampling error of the difference of two yields (hypot of their standard errors), or
    None when a row has no standard error."""
    sa, sb = _num(a.get("yield_se")), _num(b.get("yield_se"))
    return None if sa is None or sb is None else math.hypot(sa, sb)


def _num(v):
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _pct_or_na(v) -> str:
    return "n/a" if _num(v) is None else _pct(v)


def _label(row) -> str:
    return (
        f"{row['bender']}, A_r0 = {_f(row['A_r0_mm2'], '.4g')} mm², d = {_f(row['d_mm'], '.4g')} mm, "
        f"x0 = {_f(row['x0_mm'] * 1e3, '.4g')} µm"
    )


def _design(row) -> dict:
    keys = [
        "rank",
        *DESIGN_CORE_COLUMNS,
        "yield",
        "yield_se",
        "yield_no_remnant",
        "yield_remnant_max",
        "remnant_V",
        "remnant_max_V",
        *DRIVE_COLUMNS,
        "yield_drive",
        "stroke_margin_p05_um",
        "force_margin_p05_N",
        "q_null_p95_lpm",
        "x_null_um",
        "worst_tolerance",
        "robust_rank",
        "confirmed_status",
        "failed_requirements",
    ]
    out = {}
    for k in keys:
        if k in row:
            v = row[k]
            out[k] = v if isinstance(v, str) else (_num(v) if not isinstance(v, (bool,)) else bool(v))
            if k == "rank" and out[k] is not None:
                out[k] = int(out[k])
    for c in TOL_CONSTRAINTS:
        for p in ("fail_", "only_"):
            if p + c in row:
                out[p + c] = _num(row[p + c])
    for k in row.keys() if hasattr(row, "keys") else ():
        if str(k).startswith("yield_without_"):
            out[k] = _num(row[k])
    return out


def _binding(row):
    fails = {c: _num(row.get(f"fail_{c}")) or 0.0 for c in TOL_CONSTRAINTS}
    c = max(fails, key=fails.get)
    if fails[c] <= 0:
        return None
    only = _num(row.get(f"only_{c}")) or 0.0
    return {
        "constraint": c,
        "fails_in": fails[c],
        "fails_alone_in": only,
        "yield_if_relaxed": (_num(row.get("yield")) or 0.0) + only,
        "how": RELAX_TEXT[c],
    }


def _worst(row, tol: Tolerances | None):
    p = row.get("worst_tolerance") or ""
    if not p:
        return None
    t = tol.get(p) if tol is not None else None
    return {
        "parameter": p,
        "meaning": PARAMETERS[p][1],
        "spread": t.text() if t is not None else "",
        "source": t.source if t is not None else "",
        "yield_without": _num(row.get(f"yield_without_{p}")),
    }


def _n_failed(row, status) -> float:
    """Checks of the full model a confirmed design fails (inf for a failed simulation)."""
    if status == "error":
        return math.inf
    n, met = _num(row.get("n_requirements")), _num(row.get("n_met"))
    if n is not None and met is not None:
        return n - met
    text = row.get("failed_requirements")
    return float(len([x for x in str(text).split("; ") if x])) if isinstance(text, str) else 0.0


#: full-model metrics quoted in the recommendation, when the confirmation has them
_QUOTED = (
    "rise_time_ms",
    "overshoot_pct",
    "settling_time_ms",
    "hold_ripple_um",
    "q_null_lpm",
    "phase_lag_deg",
)


def _drive_sentence(best) -> str | None:
    """The sentence on the simplified null leakage at the design's own drive (the confirmed
    table's drive columns) and, where the drive test's history gave it, at the bender state its
    loop left at null; None without them."""
    qd, vd = _num(best.get("q_null_drive_lpm")), _num(best.get("V_drive_max_V"))
    if qd is None or vd is None:
        return None
    yd = _num(best.get("yield_drive"))
    test = best.get("drive_test") if isinstance(best.get("drive_test"), str) else ""
    off = _num(best.get("V_offset_null_V")) or 0.0
    ql, vl = _num(best.get("q_null_loop_lpm")), _num(best.get("V_null_loop_V"))
    compare = f", to compare with the full model's q_null_lpm_at_{test}" if test else ""
    head = (
        f"Its {test + ' ' if test else ''}test drives the amplifiers to {_sig(vd)} V, which leaves a "
        f"remnant of {_f(best.get('remnant_drive_V'), '.2g')} V"
    )
    if ql is not None and vl is not None:
        return (
            head
            + (
                f"; its controller's dead-band compensation holds {_sig(off)} V at null on top of it"
                if off > 0
                else ""
            )
            + f". At the bender state its loop left at null (which leaks as a steady {_sig(vl)} V at the "
            f"bender would), the simplified null leakage is {_sig(ql)} L/min per valve"
            + (f" and the yield {_pct(yd)}" if yd is not None else "")
            + f" (q_null_loop_lpm{compare}; yield_drive); from the drive and the offset alone it reads "
            f"{_sig(qd)} L/min (q_null_drive_lpm)."
        )
    held = (
        f"; its controller's dead-band compensation holds {_sig(off)} V at null on top of it, and with "
        "both the simplified null leakage, an upper estimate (the loop moves at null), is "
        if off > 0
        else ": with that remnant the simplified null leakage is "
    )
    return (
        head
        + f"{held}{_sig(qd)} L/min per valve"
        + (f" and the yield {_pct(yd)}" if yd is not None else "")
        + (f" (q_null_drive_lpm{compare}; yield_drive)." if test else " (q_null_drive_lpm, yield_drive).")
    )


def _full_model_sentence(row, requirements, status) -> str | None:
    if not status:
        return None
    labels = sorted(
        {str(k).split("_at_", 1)[1] for k in row.keys() if str(k).startswith("success_at_")},
        key=lambda lab: (lab.endswith("Hz"), float(lab[:-2] if lab.endswith(("mm", "Hz")) else 0)),
    )
    quoted = []
    steps = [lab for lab in labels if lab.endswith("mm")]
    sines = [lab for lab in labels if lab.endswith("Hz")]
    for metric in _QUOTED:
        pick = sines[:1] if metric == "phase_lag_deg" else steps[-1:]
        for lab in pick:
            v = _num(row.get(f"{metric}_at_{lab}"))
            if v is not None:
                quoted.append(f"{metric} {v:.3g} at {lab}")
    metrics = ", ".join(quoted)
    n = _num(row.get("n_requirements"))
    if status == "pass":
        head = f"In the full model it meets every requirement ({int(n) if n else 'all'} checks)"
    elif status == "unchecked":
        head = "In the full model it ran with no requirement to check"
    elif status == "error":
        return f"Its full-model simulation failed: {row.get('failures', '')}."
    else:
        failed = [x for x in str(row.get("failed_requirements", "")).split("; ") if x]
        more = f" and {len(failed) - 3} more" if len(failed) > 3 else ""
        head = (
            f"In the full model it fails {len(failed)}"
            + (f" of {int(n)}" if n else "")
            + " checks: "
            + "; ".join(failed[:3])
            + more
        )
    out = head + (f" ({metrics})." if metrics else ".")
    if row.get("robust_status") == "fail":
        rf = [x for x in str(row.get("robust_failed", "")).split("; ") if x]
        more = f" and {len(rf) - 3} more" if len(rf) > 3 else ""
        out += (
            f" Over the band of the parameters the paper leaves open ([unknowns]) it fails {len(rf)} checks at "
            f"the band's worst: " + "; ".join(rf[:3]) + more + "."
        )
    elif row.get("robust_status") == "pass":
        out += " It meets them over the whole band of the parameters the paper leaves open ([unknowns]) too."
    return out


def recommend(
    candidates,
    *,
    min_yield: float,
    met: bool,
    tol: Tolerances | None = None,
    requirements=(),
    references=None,
    n_samples: int | None = None,
    summary: str = "",
    required: bool = True,
) -> dict:
    """The recommendation record (JSON-ready) from the attributed candidates (rows of
    :func:`explorer.analysis.robust.selection.attribute`, optionally with ``confirmed_status`` and the full-model
    metric columns) and the reference designs (same columns plus ``name``).

    ``required``: whether the study sets ``min_yield`` (a requirement of the run); else it is the
    default target and the sentences call it that, never "required"."""
    rows = [r for _, r in candidates.iterrows()] if len(candidates) else []
    refs = [] if references is None else [r for _, r in references.iterrows()]
    if not rows:
        return {
            "design": None,
            "meets_min_yield": False,
            "min_yield": min_yield,
            "warning": "no feasible design to recommend",
            "sentences": ["No feasible design to recommend."],
            "text": "No feasible design to recommend.",
            "reference_designs": [_design(r) | {"name": r.get("name")} for r in refs],
        }
    status = [r.get("confirmed_status") if isinstance(r.get("confirmed_status"), str) else "" for r in rows]
    confirmed_any = any(status)
    passing = [r for r, s in zip(rows, status) if s == "pass"]
    if passing:
        pool = passing
    elif confirmed_any:
        # none passes: the ones that fail fewest checks of the full model (a failed run: last)
        fails = [_n_failed(r, st) for r, st in zip(rows, status)]
        pool = [r for r, f in zip(rows, fails) if f == min(fails)]
    else:
        pool = rows
    # what the design was chosen among, in words (the sentences name it and count it)
    if passing:
        among = f"the {len(pool)} distinct candidate{'s' if len(pool) != 1 else ''} that pass the full model"
    elif confirmed_any:
        among = f"the {len(pool)} distinct candidate{'s' if len(pool) != 1 else ''} failing fewest full-model checks"
    else:
        among = f"the {len(pool)} distinct candidate{'s' if len(pool) != 1 else ''} compared"
    target = (
        f"the required {_pct(min_yield)}"
        if required
        else f"the {_pct(min_yield)} target (a default: the study sets no min_yield)"
    )

    def key_meet(r):
        return (float(r["qvr_max_lpm"]), -float(r["stroke_margin_p05_um"]))

    def key_yield(r):
        return (-float(r["yield"]), float(r["qvr_max_lpm"]))

    meeting = [r for r in pool if float(r["yield"]) >= min_yield]
    order = sorted(meeting, key=key_meet) + sorted(
        [r for r in pool if float(r["yield"]) < min_yield], key=key_yield
    )
    best = order[0]
    runner = order[1] if len(order) > 1 else None
    meets = float(best["yield"]) >= min_yield
    binding = _binding(best)
    worst = _worst(best, tol)
    S = n_samples or (tol.n_samples if tol is not None else None)

    s = []
    # "Build" only for a design the full model passed and whose yield meets the target: never
    # for one that fails checks (a designer reads the first sentence as the instruction)
    if passing and meets:
        s.append(f"Build {_label(best)}.")
    elif passing:
        s.append(f"Best design: {_label(best)}; it passes the full model, but its yield is short (below).")
    elif confirmed_any:
        n_fail = _n_failed(best, best.get("confirmed_status"))
        what = (
            "its run failed"
            if not math.isfinite(n_fail)
            else f"it fails {n_fail:.0f} full-model check{'s' if n_fail != 1 else ''} at nominal"
        )
        band = best.get("robust_failed")
        n_band = len([x for x in str(band).split("; ") if x]) if isinstance(band, str) and band else 0
        if n_band and math.isfinite(n_fail):
            what += f", {n_band} at the worst case of the unknowns' band"
        s.append(
            f"No confirmed design passes the full model. Nearest: {_label(best)} ({what}): not a design to "
            "build as it stands."
        )
    else:
        s.append(f"Best on the simplified model: {_label(best)} (not confirmed on the full model).")
    y, se = float(best["yield"]), _num(best.get("yield_se"))
    ytxt = f"{_pct(y)} of valves built to the declared tolerances meet every constraint" + (
        f" ({S} quasi-random samples, ±{_pct(se, 2)})" if S and se is not None else ""
    )
    warning = None
    if meets:
        s.append(f"{ytxt}, above {target}.")
    else:
        s.append(f"{ytxt}: below {target}.")
        why = []
        if worst is not None:
            why.append(
                f"the tolerance that costs most yield is the {worst['meaning']} ({worst['spread']}); "
                f"without it the yield would be {_pct_or_na(worst['yield_without'])}"
            )
        if binding is not None:
            why.append(
                f"the constraint that fails most often is {CONSTRAINT_TEXT[binding['constraint']]} "
                f"({_pct(binding['fails_in'])} of samples)"
            )
        warning = (
            (
                "No design of this study meets the yield"  # none of the whole ranking does
                if not met
                else f"None of {among} meets the yield"
            )
            + f" of {_pct(min_yield)}"
            + (" the study requires" if required else " (a default target: the study sets no min_yield)")
            + (" (" + "; ".join(why) + ")" if why else "")
            + f"; the one with the highest yield among {among} is recommended instead."
        )
        s.append(warning)
        tie = _yield_tie(best, runner) if runner is not None else None
        if tie is not None and abs(float(runner["yield"]) - float(best["yield"])) <= tie:
            s.append(
                f"Its yield and the runner-up's ({_pct(runner['yield'])}) differ by less than the sampling "
                f"error (±{_pct(tie, 2)}): on yield the two are a tie."
            )
    y0, ym = _num(best.get("yield_no_remnant")), _num(best.get("yield_remnant_max"))
    if y0 is not None and ym is not None:
        s.append(
            f"That yield checks the null leakage after motion with a hysteresis remnant of "
            f"{_f(best.get('remnant_V'), '.2g')} V (eq 24 after drives to the most the loop can command, the Bouc-Wen "
            f"coefficients the paper does not print at their defaults); over their [unknowns] ranges the "
            f"remnant reaches {_f(best.get('remnant_max_V'), '.2g')} V and the yield {_pct(ym)}, and with no "
            f"remnant it is {_pct(y0)}: read the yield as that band, and the full model's null leakage after "
            f"the study's own tests (confirmed table) as what these tests leave."
        )
    s.append(
        f"Its stroke margin is {_f(best['stroke_margin_um'], '.3g')} µm nominal and "
        f"{_f(best['stroke_margin_p05_um'], '.3g')} µm at the 5th percentile; its force margin "
        f"{_f(best['force_margin_N'], '.3g')} N nominal, {_f(best['force_margin_p05_N'], '.3g')} N at the "
        f"5th percentile."
    )
    qn95 = _num(best.get("q_null_p95_lpm"))
    xn = _num(best.get("x_null_um"))
    state = f"floating {xn:.2g} µm off its seat" if xn is not None and xn > 0 else "seated"
    s.append(
        f"It draws {_f(best['qvr_max_lpm'], '.3g')} L/min of pilot flow at full spool speed; the simplified "
        f"model puts its null leakage after motion, with the remnant above, at {_f(best['q_null_lpm'], '.3g')} "
        f"L/min per valve ({state}"
        + (f"; {_f(qn95, '.3g')} L/min at the 95th percentile of the tolerances" if qn95 is not None else "")
        + "), the worst case over the drive but not over the controller (dead-band compensation can lift "
        "the valve further): the full model's value after each of the study's tests is "
        "q_null_lpm_at_<test> in the confirmed table."
    )
    drive = _drive_sentence(best)
    if drive:
        s.append(drive)
    fm = _full_model_sentence(
        best,
        requirements,
        best.get("confirmed_status") if isinstance(best.get("confirmed_status"), str) else "",
    )
    if fm:
        s.append(fm)
    elif not confirmed_any:
        s.append("It was not run through the full model.")
    if confirmed_any and not passing:
        s.append(
            "No candidate passes the full model's requirements; among those failing fewest checks the "
            "rule above chose."
        )
    if runner is not None:
        dq = float(runner["qvr_max_lpm"]) - float(best["qvr_max_lpm"])
        dm = float(runner["stroke_margin_p05_um"]) - float(best["stroke_margin_p05_um"])
        dy = float(runner["yield"]) - float(best["yield"])
        tie = _yield_tie(best, runner)
        if tie is not None and abs(dy) <= tie:
            ytext = (
                f"the same yield within the sampling error ({_pct(runner['yield'])} against "
                f"{_pct(best['yield'])}, ±{_pct(tie, 2)})"
            )
        else:
            ytext = f"{_more_less(dy * 100, 'points', 'yield', 'more', 'fewer')} ({_pct(runner['yield'])})"
        s.append(
            f"The runner-up, {_label(runner)}, draws {_more_less(dq, 'L/min', 'pilot flow')}, has "
            f"{_more_less(dm, 'µm', '5th-percentile stroke margin')} and {ytext}."
        )
    if binding is not None:
        s.append(
            f"What limits it: {CONSTRAINT_TEXT[binding['constraint']]}, which fails in "
            f"{_pct(binding['fails_in'])} of samples ({_pct(binding['fails_alone_in'])} alone); "
            f"{binding['how']} would raise the yield to {_pct(binding['yield_if_relaxed'])}."
        )
    else:
        s.append("No constraint fails in any sample.")
    if worst is not None and meets:
        s.append(
            f"The tolerance that costs most yield is the {worst['meaning']} ({worst['spread']}): without it "
            f"the yield would be {_pct_or_na(worst['yield_without'])}."
        )
    ref_out = []
    for r in refs:
        rec = _design(r) | {"name": r.get("name")}
        ref_out.append(rec)
        s.append(
            f"Reference design {r.get('name')} ({_label(r)}): yield {_pct(r['yield'])}, stroke margin "
            f"{_f(r['stroke_margin_um'], '.3g')} µm nominal, {_f(r['stroke_margin_p05_um'], '.3g')} µm at the "
            f"5th percentile, pilot flow {_f(r['qvr_max_lpm'], '.3g')} L/min"
            + ("" if bool(r.get("feasible", True)) else f", nominally infeasible ({r.get('violated', '')})")
            + "."
        )
        st = r.get("confirmed_status") if isinstance(r.get("confirmed_status"), str) else ""
        if st:
            s.append(
                _full_model_sentence(r, requirements, st).replace(
                    "In the full model it", "In the full model the reference"
                )
            )
    return {
        "design": _design(best),
        "meets_min_yield": bool(meets),
        "min_yield": float(min_yield),
        "any_design_meets_min_yield": bool(met),
        "warning": warning,
        "binding_constraint": binding,
        "worst_tolerance": worst,
        "runner_up": _design(runner) if runner is not None else None,
        "reference_designs": ref_out,
        "yield_required": bool(required),
        "compared": len(pool),
        "rule": (
            "among the distinct candidates that pass the full model (when none does: those failing fewest "
            "checks; all when none was run), the lowest nominal pilot flow among those meeting min_yield, "
            "else the highest yield"
        ),
        "summary": summary,
        "sentences": s,
        "text": " ".join(s),
    }
