"""Fuzz test (issue 16, build item 10): mutated study files and command lines never give a
traceback or a hang, and exit with a documented status.

A bounded, derandomised number of examples runs in CI (about 30 s); the longer, random campaign
is ``python benchmarks/fuzz_inputs.py``. Strategies and checks: ``tests/_fuzz.py``.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from _fuzz import PAPER, check_cli, check_load, cli_args, mutated_study
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import explorer

CI = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@CI
@given(text=mutated_study())
def test_mutated_study_files_load_or_give_one_line(text):
    """Every mutated study loads or is refused with one line; a loaded one also evaluates."""
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "fuzz.toml"
        p.write_text(text, encoding="utf-8", errors="surrogatepass")
        got = check_load(p)
        if isinstance(got, explorer.Study):
            check_cli(
                [
                    "evaluate",
                    str(p),
                    "--Ar0",
                    "0.1",
                    "--d",
                    "1.0",
                    "--bender",
                    got.benders.names[0],
                    "--json",
                ],
                seconds=30,
            )


@settings(
    max_examples=40,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(data=st.data())
def test_command_lines_give_a_documented_status(data):
    """Generated command lines of evaluate/simulate/catalog/optimise: a documented exit status,
    one line for a user error, no traceback, no hang."""
    with tempfile.TemporaryDirectory() as tmp:
        argv = data.draw(cli_args(str(PAPER), tmp))
        check_cli(argv, seconds=60)
