"""``explorer evaluate`` end to end: the JSON contract."""

import json

from helpers.cli import run_cli
from helpers.paths import PAPER


def test_cli_evaluate_json_contract():
    r = run_cli("evaluate", PAPER, "--Ar0", "0.1", "--d", "1.0", "--bender", "CMBR08", "--json")
    assert r.returncode == 0, r.stderr
    rec = json.loads(r.stdout)
    for key in [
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
    ]:
        assert key in rec
    assert rec["feasible"] is True and rec["violated"] == []
    assert abs(rec["x_max_mm"] - 0.05406) <= 0.000005
