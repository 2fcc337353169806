"""The tuning searches the controller structure with the gains ([tuning] structures), within
the same budget: deterministic, serial = parallel, and on the paper's design it leaves the
plain PID, which hunts at hold on the 0.7 mm step, for a structure that holds."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import pytest

from explorer.analysis.control.tuning import TuningSpec, tune_system
from explorer.physics.transient.benches import StepTest
from explorer.physics.transient.paper import paper_system


@dataclass(frozen=True)
class Req:
    metric: str
    max: float | None = None
    min: float | None = None
    test: str | None = None
    strict: bool = False

    def text(self):
        return f"<= {self.max}"


TESTS = [("0.7mm", StepTest(step=0.7e-3, repeats=2))]
REQS = (Req("hold_ripple_um", max=20.0), Req("overshoot_pct", max=10.0), Req("settling_time_ms", max=15.0))


def test_spec_options_search_ci_once_and_refuse_unknown_structures():
    spec = TuningSpec(structures=("pid", "pid+ci"), anti_windup=("none", "clamping"))
    assert spec.options() == [("pid", "none"), ("pid", "clamping"), ("pid+ci", "clamping")]
    with pytest.raises(ValueError, match="structures"):
        TuningSpec(structures=("pd",))


def test_tuning_finds_a_controller_that_holds_where_the_paper_pid_hunts():
    spec = TuningSpec(structures=("pid", "pid+ci"), max_simulations=30, scan=4, margin=0.0)
    r = tune_system(paper_system(), TESTS, REQS, spec)
    assert r.start_structure == "pid" and r.start_missed  # the paper's PID hunts (ripple > 20 um)
    assert any("hold_ripple_um_worst" in m for m in r.start_missed)
    assert r.feasible and r.structure in ("pid", "pid+ci")
    m = r.metrics["0.7mm"]
    assert m["hold_ripple_um_worst"] <= 20.0 and m["settling_time_ms_worst"] <= 15.0
    assert r.n_simulations <= 30


def test_structure_tuning_is_deterministic_and_serial_equals_parallel():
    spec = TuningSpec(structures=("pid", "pid+ci", "pid+dbc"), max_simulations=16, scan=3, seed=3)
    a = tune_system(paper_system(), TESTS, REQS, spec)
    b = tune_system(paper_system(), TESTS, REQS, spec)
    with ProcessPoolExecutor(2) as pool:
        c = tune_system(paper_system(), TESTS, REQS, spec, map_fn=pool.map)
    for other in (b, c):
        assert (other.gains, other.structure, other.anti_windup, other.score) == (
            a.gains,
            a.structure,
            a.anti_windup,
            a.score,
        )
        assert repr(other.metrics) == repr(a.metrics)  # NaN included
