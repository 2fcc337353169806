"""Fuzz test (issue 16, build item 10): generated command lines never give a traceback or a hang,
and exit with a documented status. Strategies and checks: ``tests/helpers/fuzzing.py``."""

from __future__ import annotations

import tempfile

import pytest
from helpers.fuzzing import PAPER, check_cli, cli_args
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st


@pytest.mark.slow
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
