"""The run's report: ``report.html`` through :mod:`explorer.plots.report_page` (plotly is imported only
there), with the time histories of the largest step test of the best confirmed designs.

To add a report section: build it here from the :class:`PipelineResult` and pass it to
:func:`explorer.plots.report_page.write_report` as an ``extra_tables`` entry (a pandas table) or an
``extra_blocks`` entry (``(heading, html or plotly Figure)``).
"""

from __future__ import annotations

import html
import os
from pathlib import Path

import pandas as pd

from explorer.core.columns import DESIGN_CORE_COLUMNS
from explorer.inputs.study.tests import label_freq, label_length
from explorer.pipeline.cache import load_history
from explorer.pipeline.report.bands_section import band_report_sections
from explorer.pipeline.report.confirm_section import confirmation_block
from explorer.plots.recommendation_card import recommendation_block
from explorer.plots.report_page import write_report
from explorer.plots.time_histories import time_history_figure

__all__ = ["write_run_report", "REPORT_TRANSIENTS", "REPORT_POINTS"]


#: time-history figures in report.html: the best confirmed designs' (each figure is heavy), and
#: the samples per trace drawn there (the full histories stay in histories/)
REPORT_TRANSIENTS = 8

REPORT_POINTS = 2000


#: the optimum's columns in the report
_OPTIMUM_KEYS = (
    *DESIGN_CORE_COLUMNS,
    "active",
    "why_not_better",
    "message",
)


def write_run_report(res) -> dict:
    """report.html through explorer.plots (plotly is imported only there), with the time histories
    of the largest step test of each confirmed design."""
    extra = {}
    if res.optimum is not None:
        o = res.optimum.optimum
        extra["Optimum (exact, cvxpy)"] = pd.DataFrame([{k: o[k] for k in _OPTIMUM_KEYS if k in o}])
    band_tables, band_blocks = band_report_sections(res)  # controllers, bands
    extra.update(band_tables)
    path = write_report(
        res.out_dir,
        res.study_result,
        confirmed=res.confirmed,
        transient_figures=_transient_figures(res),
        pareto=res.optimum.pareto if res.optimum is not None else None,
        extra_tables=extra,
        extra_blocks=([confirmation_block(res, res.requirements)] if res.confirmed is not None else [])
        + band_blocks
        + _datasheet_links(res),
        first_blocks=[recommendation_block(res.recommendation)] if res.recommendation else (),
        recommended=(res.recommendation or {}).get("design"),
        references=res.robust.references if res.robust is not None else None,
    )
    return {"report": path}


def _transient_figures(res) -> list:
    """(title, figure) of the largest step's time history of each confirmed design (the first
    :data:`REPORT_TRANSIENTS`, decimated to about :data:`REPORT_POINTS` points)."""
    figures = []
    if res.confirmed is None or not len(res.confirmed):
        return figures
    tests = res.study.tests.resolve(res.study.main_stage.max_stroke)
    label = label_length(max(tests.steps)) if tests.steps else label_freq(tests.sines[0])
    for row in res.confirmed.head(REPORT_TRANSIENTS).itertuples():
        hist = res.confirmed.loc[row.Index].get(f"history_at_{label}", "")
        if isinstance(hist, str) and hist:
            frame = load_history(res.out_dir / hist)
            frame = frame.iloc[:: max(1, len(frame) // REPORT_POINTS)]  # the page stays light
            title = (
                f"rank {row.rank} {row.bender} A_r0={row.A_r0_mm2:.4g} mm² d={row.d_mm:.4g} mm, {label} test"
            )
            figures.append((title, time_history_figure(frame, title=title)))
    return figures


def _datasheet_links(res) -> list:
    """The section linking the datasheets written beside the report (pages of their own)."""
    sheets = [
        (k.split(" ", 1)[1], Path(v)) for k, v in (res.files or {}).items() if str(k).startswith("datasheet ")
    ]
    if not sheets:
        return []
    links = "".join(
        f'<li><a href="{html.escape(os.path.relpath(p, res.out_dir))}">{html.escape(name)}</a></li>'
        for name, p in sheets
    )
    text = f"<p>The valve's datasheet from the full model (ISO 10770-1 style), a page of its own:</p><ul>{links}</ul>"
    return [("Datasheets", text)]
