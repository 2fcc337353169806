"""Column names the tests expect of the outputs (written here once: the unit in each name is the
public contract, docs/outputs.md)."""

#: a design's simplified-model columns: ``explorer evaluate --json`` keys and ranked.csv columns
DESIGN_COLUMNS = (
    "A_r0_mm2",
    "d_mm",
    "bender",
    "x0_mm",
    "x_max_mm",
    "p_l_bar",
    "p_r_bar",
    "qvr_max_lpm",
    "F_flow0_N",
    "stroke_margin_um",
    "force_margin_N",
    "meter_ratio",
    "q_null_lpm",
    "Q_max_lpm",
    "feasible",
    "violated",
)
