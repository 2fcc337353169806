"""Fixtures of the analysis tests: the paper's and the 8 mm / 280 bar studies, loaded as the
tuning and band tests name them."""

import pytest

import explorer


@pytest.fixture(scope="module")
def paper():
    return explorer.load_study("studies/paper.toml")


@pytest.fixture(scope="module")
def large():
    return explorer.load_study("studies/large_spool.toml")
