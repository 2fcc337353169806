"""``explorer evaluate`` end to end: the JSON contract."""

import json

from helpers.cli import run_cli
from helpers.columns import DESIGN_COLUMNS
from helpers.paths import PAPER


def test_cli_evaluate_json_contract():
    r = run_cli("evaluate", PAPER, "--Ar0", "0.1", "--d", "1.0", "--bender", "CMBR08", "--json")
    assert r.returncode == 0, r.stderr
    rec = json.loads(r.stdout)
    for key in DESIGN_COLUMNS:
        assert key in rec
    assert rec["feasible"] is True and rec["violated"] == []
    assert abs(rec["x_max_mm"] - 0.05406) <= 0.000005
