"""The report's first section: the design to build and why, from the recommendation
record of :func:`explorer.analysis.robust.recommendation.recommend`, with the candidates and reference designs in a
table of their yields and margins."""

from __future__ import annotations

import html
import math

__all__ = ["recommendation_block", "answer_html", "RECOMMENDATION_COLUMNS"]

#: (key, heading, format) of the table under the sentences
RECOMMENDATION_COLUMNS = [
    ("role", "", "s"),
    ("bender", "bender", "s"),
    ("A_r0_mm2", "A_r0 mm²", ".4g"),
    ("d_mm", "d mm", ".4g"),
    ("x0_mm", "x0 mm", ".4g"),
    ("qvr_max_lpm", "qvr_max L/min", ".3g"),
    ("yield", "yield", ".1%"),
    ("stroke_margin_um", "stroke margin µm", ".3g"),
    ("stroke_margin_p05_um", "stroke margin p05 µm", ".3g"),
    ("force_margin_p05_N", "force margin p05 N", ".3g"),
    ("q_null_lpm", "q_null L/min", ".3g"),
    ("q_null_p95_lpm", "q_null p95 L/min", ".3g"),
    ("worst_tolerance", "worst tolerance", "s"),
    ("confirmed_status", "full model", "s"),
]


def _cell(v, fmt: str) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    if fmt == "s":
        return html.escape(str(v))
    try:
        return format(float(v), fmt)
    except (TypeError, ValueError):
        return html.escape(str(v))


def _rows(rec: dict) -> list[dict]:
    rows = []
    best = rec.get("design") or {}
    key = (best.get("bender"), best.get("A_r0_mm2"), best.get("d_mm"), best.get("x0_mm"))
    runner = rec.get("runner_up") or {}
    rkey = (runner.get("bender"), runner.get("A_r0_mm2"), runner.get("d_mm"), runner.get("x0_mm"))
    for c in rec.get("candidates") or []:
        k = (c.get("bender"), c.get("A_r0_mm2"), c.get("d_mm"), c.get("x0_mm"))
        role = "recommended" if k == key else "runner-up" if k == rkey else "candidate"
        rows.append({**best, **c, "role": role} if role == "recommended" else {**c, "role": role})
    for r in rec.get("reference_designs") or []:
        rows.append({**r, "role": f"reference: {r.get('name', '')}"})
    return rows


def _status(rec: dict) -> str:
    """ "meets" / "no design meets" (the record's own status when it has one)."""
    status = rec.get("status")
    if isinstance(status, str) and status:
        return status
    if not rec.get("design"):
        return "no feasible design"
    return "meets" if rec.get("meets_min_yield") else "no design meets"


def _pct(v) -> str:
    try:
        v = float(v)
    except (TypeError, ValueError):
        return "–"
    return f"{100 * v:.3g}%" if math.isfinite(v) else "–"


def _trade_offs(rec: dict) -> list[str]:
    """The record's trade-offs as sentences (strings, or records with a ``text``)."""
    out = []
    for x in rec.get("trade_offs") or []:
        text = x.get("text") or x.get("sentence") if isinstance(x, dict) else x
        if text:
            out.append(str(text))
    return out


def answer_html(rec: dict) -> str:
    """The first screen: the status, the design to build, its checks at a glance, the runner-up
    and the trade-off (when the record has one)."""
    status = _status(rec)
    ok = status == "meets"
    best = rec.get("design") or {}
    sentences = list(rec.get("sentences") or [])
    parts = [
        f'<p class="status {"status-ok" if ok else "status-no"}" id="answer-status">'
        f"<b>{html.escape(status)}</b></p>"
    ]
    if sentences:
        parts.append(f'<p class="build"><b>{html.escape(sentences[0])}</b></p>')
    if best:
        target = rec.get("min_yield")
        word = "required" if rec.get("yield_required") else "target"
        checks = [
            f"yield {_pct(best.get('yield'))} ({word} {_pct(target)}) {'✓' if rec.get('meets_min_yield') else '✗'}",
            f"full model: {html.escape(str(best.get('confirmed_status') or 'not run'))}",
            f"pilot flow {_cell(best.get('qvr_max_lpm'), '.3g')} L/min",
            f"stroke margin {_cell(best.get('stroke_margin_um'), '.3g')} µm "
            f"(p05 {_cell(best.get('stroke_margin_p05_um'), '.3g')} µm)",
            f"force margin {_cell(best.get('force_margin_N'), '.3g')} N",
        ]
        parts.append('<ul class="checks">' + "".join(f"<li>{c}</li>" for c in checks) + "</ul>")
    warning = rec.get("warning")
    if warning:
        parts.append(f'<p class="warn"><b>{html.escape(warning)}</b></p>')
    runner = next((s for s in sentences if s.startswith("The runner-up")), None)
    if runner:
        parts.append(f'<p class="runner">{html.escape(runner)}</p>')
    for s in _trade_offs(rec):
        parts.append(f'<p class="trade">Trade-off: {html.escape(s)}</p>')
    return '<div class="answer" id="answer">' + "\n".join(parts) + "</div>"


def recommendation_block(rec: dict) -> tuple[str, str]:
    """``("Recommendation", html)``: the answer first (:func:`answer_html`), then the reasons
    (every sentence) and the table of the candidates and references."""
    parts = [answer_html(rec)]
    warning = rec.get("warning")
    sentences = [s for s in list(rec.get("sentences") or []) if s != warning]
    why = ["<p>" + " ".join(html.escape(s) for s in sentences) + "</p>"]
    if rec.get("summary"):
        why.append(
            f'<p class="meta">{html.escape(rec["summary"])}. Rule: {html.escape(rec.get("rule", ""))}.</p>'
        )
    rows = _rows(rec)
    if rows:
        head = "".join(f"<th>{html.escape(h)}</th>" for _, h, _ in RECOMMENDATION_COLUMNS)
        body = "".join(
            "<tr>" + "".join(f"<td>{_cell(r.get(k), f)}</td>" for k, _, f in RECOMMENDATION_COLUMNS) + "</tr>"
            for r in rows
        )
        why.append(
            f'<div class="scroll"><table class="data"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>'
        )
    tols = rec.get("tolerances") or []
    if tols:
        items = "".join(
            f"<li>{html.escape(t['parameter'])}: {html.escape(t['text'])} — {html.escape(t['source'])}</li>"
            for t in tols
        )
        why.append(f"<details><summary>Tolerances (the yield's inputs)</summary><ul>{items}</ul></details>")
    parts.append(
        "<details><summary>Why, and the candidates compared</summary>" + "\n".join(why) + "</details>"
    )
    return "Recommendation", "\n".join(parts)
