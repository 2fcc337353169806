"""Output grids checked before the full model runs (explorer.physics.transient.grid): too
coarse, or too long for memory, is refused with the value that works."""

from __future__ import annotations

import pytest
from helpers.cli import one_line_user_error, run_explorer
from helpers.paths import PAPER

import explorer
from explorer.core.errors import StudyError


def test_coarse_output_grid_is_refused(tmp_path):
    """Defect 14: ``[solver] output_step = "1 s"`` reported success, with a 50 Hz phase lag of
    3e-13 deg and 0 % overshoot. The run and simulate refuse it with the value that works
    (independent numbers: 1/(50 x 50 Hz) = 0.4 ms; 0.8 x 0.3 mm / (1.1 x 0.25 m/s) / 20 = 43.6 µs)."""
    from explorer.physics.transient import SineTest, StepTest
    from explorer.physics.transient.grid import check_output_grid

    with pytest.raises(StudyError, match=r"output_step <= 0\.4 ms"):
        check_output_grid(SineTest(frequency=50.0, amplitude=1e-3), 1.0, 0.25)
    with pytest.raises(StudyError, match="output_step <= 43.6 µs"):
        check_output_grid(StepTest(step=0.3e-3), 1e-3, 0.25)
    check_output_grid(SineTest(frequency=50.0, amplitude=1e-3), 0.4e-3, 0.25)  # the bound itself works
    check_output_grid(StepTest(step=0.3e-3), 1e-5, 0.25)  # the default grid works
    p = tmp_path / "s.toml"
    p.write_text(PAPER.read_text().replace("[ranking]", '[solver]\noutput_step = "1 s"\n\n[ranking]'))
    one_line_user_error(run_explorer("run", p, "--out", tmp_path / "o"), "output_step", "µs")
    one_line_user_error(
        run_explorer("simulate", p, "--Ar0", "0.1", "--d", "1.0", "--bender", "CMBR08", "--sine", "50"),
        "output_step <= 0.4 ms",
    )


def test_api_simulate_refuses_a_test_too_long_for_memory():
    """Defect 9 through the API: ``explorer.simulate`` with a 0.01 Hz sine (500 s of 10 µs
    samples, about 7.5 GiB) is refused before any allocation, naming the output_step that works."""
    from explorer.physics.transient import SineTest

    with pytest.raises(StudyError, match="set output_step between"):
        explorer.simulate(
            explorer.load_study(PAPER),
            {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"},
            SineTest(frequency=0.01, amplitude=1e-3),
        )
