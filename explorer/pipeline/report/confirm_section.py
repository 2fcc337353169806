"""The report's section on the confirmed designs: every test of each (the step sequence with all
its repeats and each sine, with the hold windows, the ±2 % band and the set point) and every
metric against its requirement, drawn by :mod:`explorer.plots.confirmation_figures` from the stored
time histories and the verdicts.
"""

from __future__ import annotations

import math

import numpy as np

from explorer.inputs.study.requirements import STEADY_WINDOW, group_requirements
from explorer.pipeline.checks import design_status, design_verdicts
from explorer.plots.confirmation_figures import confirmation_section_html

__all__ = ["confirmation_designs", "confirmation_block", "REPORT_CONFIRMED"]

#: confirmed designs drawn test by test in report.html (the best ones; about 0.2 MB each)
REPORT_CONFIRMED = 8

_FRAME = ["t_ms", "X_ref_mm", "X_mm"]


def _step_windows(test, metrics: dict) -> dict:
    """Holds, steady-state windows and null windows of a step test [ms]: the steady window is
    the last max(5 ms, two periods of a detected limit cycle) of each hold, at most half of it
    (explorer.physics.transient.metrics.step_metrics; the last repeat's limit cycle for every repeat)."""
    f = metrics.get("hunting_frequency_Hz")
    holds, windows, nulls = [], [], []
    for rise, fall, end in test.edges():
        hold = fall - rise
        avg = STEADY_WINDOW if f is None or not math.isfinite(f) or f <= 0 else max(STEADY_WINDOW, 2.0 / f)
        avg = min(avg, hold / 2)
        holds.append((rise * 1e3, fall * 1e3))
        windows.append(((fall - avg) * 1e3, fall * 1e3))
        nulls.append(((end - min(STEADY_WINDOW, end - fall)) * 1e3, end * 1e3))
    return {"step_mm": test.step * 1e3, "holds_ms": holds, "windows_ms": windows, "null_ms": nulls}


def confirmation_designs(res, requirements, limit: int = REPORT_CONFIRMED) -> list[dict]:
    """The per-design inputs of :func:`explorer.plots.confirmation_figures.confirmation_section_html`
    for the first ``limit`` rows of the confirmed table (its order: passing designs first)."""
    by_rank: dict = {}
    for t in res.tasks:
        by_rank.setdefault(t.rank, []).append(t)
    designs = []
    for row in res.confirmed.head(limit).to_dict("records"):
        ts = by_rank.get(row["rank"], [])
        tests, metrics, success = [], {}, {}
        for t in ts:
            rec = res.results.get(t.key) or {}
            metrics[t.label] = rec.get("metrics", {})
            success[t.label] = bool(rec.get("success"))
            hist = rec.get("history_file")
            if not hist:
                continue
            with np.load(res.out_dir / hist, allow_pickle=False) as npz:  # the three columns drawn only
                frame = {c: npz[c] for c in _FRAME}
            entry = {"label": t.label, "kind": t.test.kind, "frame": frame}
            if t.test.kind == "step":
                entry.update(_step_windows(t.test, metrics[t.label]))
            else:
                sine = t.test
                end = getattr(sine, "sine_end", sine.duration)
                entry["analysed_ms"] = ((sine.t_start + sine.settling_cycles * sine.period) * 1e3, end * 1e3)
            tests.append(entry)
        verdicts = design_verdicts(metrics, success, requirements)
        who = "optimiser's optimum" if row["source"] == "optimiser" else f"rank {row['rank']}"
        designs.append(
            {
                "title": (
                    f"{who}: {row['bender']} A_r0 = {row['A_r0_mm2']:.4g} mm², d = {row['d_mm']:.4g} mm, "
                    f"x0 = {row['x0_mm']:.4g} mm"
                ),
                "status": design_status(bool(row["success"]), verdicts),
                "failed": row.get("failed_requirements", "") or row.get("failures", ""),
                "tests": tests,
                "metrics": metrics,
                "verdicts": verdicts,
                "labels": [t.label for t in ts],
                "kinds": [t.test.kind for t in ts],
            }
        )
    return designs


def confirmation_block(res, requirements, limit: int = REPORT_CONFIRMED) -> tuple[str, str]:
    """(heading, html) of the report section."""
    designs = confirmation_designs(res, requirements, limit)
    n = len(res.confirmed) if res.confirmed is not None else 0
    note = (
        f'<p class="note">The first {len(designs)} of {n} confirmed designs, each test as run (time '
        f"histories drawn at about 2000 samples a trace; the full ones are in histories/).</p>"
        if n > len(designs)
        else ""
    )
    return (
        "Confirmed designs: every test against the requirements",
        note + confirmation_section_html(designs, group_requirements(requirements)),
    )
