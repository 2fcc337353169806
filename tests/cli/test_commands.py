"""The command line's registry and error handling (explorer.cli.commands): errors are one line."""

import pytest
from helpers.cli import run_cli
from helpers.paths import PAPER


@pytest.mark.parametrize(
    "args, fragment",
    [
        (("evaluate", PAPER, "--Ar0", "0.1", "--d", "1.0", "--bender", "CMBR06"), "unknown bender 'CMBR06'"),
        # `run` imports the pipeline before it reads the study: seconds of start-up
        pytest.param(("run", "no/such/study.toml"), "not found", marks=pytest.mark.slow),
        (("catalog", "--catalog", "no/such.csv"), "not found"),
    ],
)
def test_cli_errors_are_one_line(tmp_path, args, fragment):
    r = run_cli(*args, cwd=tmp_path)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and fragment in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
