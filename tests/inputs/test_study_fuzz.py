"""Fuzz test (issue 16, build item 10): mutated study files never give a traceback or a hang.

A bounded, derandomised number of examples runs in CI; the longer, random campaign is
``python benchmarks/fuzz_inputs.py``. Strategies and checks: ``tests/helpers/fuzzing.py``."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from helpers.fuzzing import check_cli, check_load, mutated_study
from hypothesis import HealthCheck, given, settings

import explorer

CI = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@pytest.mark.slow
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
