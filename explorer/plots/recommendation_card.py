"""The report's first section: the design to build and why, from the recommendation
record of :func:`explorer.analysis.robust.recommendation.recommend`, with the candidates and reference designs in a
table of their yields and margins."""

from __future__ import annotations

import html
import math

__all__ = ["recommendation_block", "RECOMMENDATION_COLUMNS"]

#: (key, heading, format) of the table under the sentences
RECOMMENDATION_COLUMNS = [
    ("role", "", "s"),
    ("bender", "bender", "s"),
    ("A_r0_mm2", "A_r0 mm²", ".4g"),
    ("d_mm", "d mm", ".4g"),
    ("x0_mm", "x0 mm", ".4g"),
    ("qvr_max_lpm", "qvr_max L/min", ".4g"),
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


def recommendation_block(rec: dict) -> tuple[str, str]:
    """``("Recommendation", html)``: the sentences (the warning first when no design meets the
    yield) and the table of the candidates and references."""
    parts = []
    warning = rec.get("warning")
    sentences = list(rec.get("sentences") or [])
    if warning:
        parts.append(
            f'<p style="border-left:4px solid #d62728;padding-left:8px"><b>{html.escape(warning)}</b></p>'
        )
        sentences = [s for s in sentences if s != warning]
    parts.append("<p>" + " ".join(html.escape(s) for s in sentences) + "</p>")
    if rec.get("summary"):
        parts.append(
            f'<p class="meta">{html.escape(rec["summary"])}. Rule: {html.escape(rec.get("rule", ""))}.</p>'
        )
    rows = _rows(rec)
    if rows:
        head = "".join(f"<th>{html.escape(h)}</th>" for _, h, _ in RECOMMENDATION_COLUMNS)
        body = "".join(
            "<tr>" + "".join(f"<td>{_cell(r.get(k), f)}</td>" for k, _, f in RECOMMENDATION_COLUMNS) + "</tr>"
            for r in rows
        )
        parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
    tols = rec.get("tolerances") or []
    if tols:
        items = "".join(
            f"<li>{html.escape(t['parameter'])}: {html.escape(t['text'])} — {html.escape(t['source'])}</li>"
            for t in tols
        )
        parts.append(f"<details><summary>Tolerances (the yield's inputs)</summary><ul>{items}</ul></details>")
    return "Recommendation", "\n".join(parts)
