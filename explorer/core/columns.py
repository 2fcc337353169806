"""Public column names shared by the tables and records of every layer (each carries its unit)."""

from __future__ import annotations

__all__ = ["DESIGN_CORE_COLUMNS"]

#: the columns that say what a design is and how it does on the simplified model, in the order
#: every table and record shows them (the design table, the report, the console, compare, the
#: optimum and the recommendation all start from these)
DESIGN_CORE_COLUMNS = (
    "bender",
    "A_r0_mm2",
    "d_mm",
    "x0_mm",
    "x_max_mm",
    "qvr_max_lpm",
    "stroke_margin_um",
    "force_margin_N",
    "meter_ratio",
    "q_null_lpm",
)
