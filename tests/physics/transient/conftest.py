"""Fixtures of the full model's tests: the paper's design as a transient system, and its 0.5 mm
step."""

import pytest

from explorer.physics.transient import StepTest, simulate
from explorer.physics.transient.paper import paper_system


@pytest.fixture(scope="module")
def system():
    return paper_system()


@pytest.fixture(scope="module")
def result():
    r = simulate(paper_system(), StepTest(0.5e-3, hold_time=10e-3, zero_time=10e-3, repeats=1))
    assert r.success, r.message
    return r
