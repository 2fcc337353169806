"""Fixtures of the plot tests: the paper's study swept and ranked (``study`` is the paper's, from
tests/conftest.py)."""

import pytest


@pytest.fixture(scope="module")
def result(study):
    from explorer.api import run_study

    return run_study(study)
