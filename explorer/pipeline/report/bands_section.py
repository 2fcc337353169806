"""The report's controller and band sections: each confirmed design's controller (tuned or fixed), the
band table (every metric as ``nominal [min, max]`` over the unknowns) and the band plot of the
step responses of each confirmed design."""

from __future__ import annotations

from explorer.pipeline.controllers import GAIN_COLUMNS
from explorer.plots.band_figures import band_figure, band_summary_table

__all__ = ["band_report_sections", "REPORT_BANDS"]

#: band figures in report.html (the best confirmed designs')
REPORT_BANDS = 8


def band_report_sections(res) -> tuple[dict, list]:
    """(extra_tables, extra_blocks) for :func:`explorer.plots.report_page.write_report`."""
    tables: dict = {}
    blocks: list = []
    confirmed = res.confirmed
    if confirmed is None or not len(confirmed):
        return tables, blocks
    cols = [
        c
        for c in (
            "rank",
            "bender",
            "confirmed_status",
            "tuning",
            *[g[0] for g in GAIN_COLUMNS],
            "anti_windup",
            "controller_structure",
            "tuning_feasible",
            "tuning_missed",
            "tuning_simulations",
            "fixed_worst_rise_time_ms",
            "robust_status",
            "robust_failed",
        )
        if c in confirmed
    ]
    if "tuning" in confirmed:
        tables["Controller of each confirmed design ([tuning])"] = confirmed[cols]
    bands = res.bands or {}
    if not bands:
        return tables, blocks
    tables["Metric bands over the unknown parameters: nominal [min, max] ([unknowns])"] = band_summary_table(
        bands, confirmed
    )
    steps = {}
    tests = res.study.tests.resolve(res.study.main_stage.max_stroke)
    for s in tests.steps:
        steps[f"{s * 1e3:g}mm"] = s
    for row in confirmed.head(REPORT_BANDS).itertuples():
        br = bands.get(int(row.rank))
        if br is None or not br.envelopes:
            continue
        title = (
            f"rank {row.rank} {row.bender} A_r0={row.A_r0_mm2:.4g} mm² d={row.d_mm:.4g} mm: responses "
            f"to every test over the unknowns"
        )
        blocks.append((title, band_figure(br, title=title, steps=steps)))
    return tables, blocks
