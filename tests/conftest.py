"""Fixtures shared by the tests of every layer: the paper's study, the small studies of the
pipeline and command-line tests, the coarse datasheet study, and headless Chromium.

Markers (pyproject ``[tool.pytest.ini_options]``): ``slow`` (more than about 5 s here),
``browser`` (needs headless Chromium) and ``timed`` (asserts a wall-clock bound: CI runs these
alone, the other slow ones two at a time). The default ``python -m pytest`` runs neither slow nor
browser; ``python -m pytest -m "slow or browser"`` runs them, ``python -m pytest -m ""`` everything.
"""

from __future__ import annotations

import os
import tempfile
import tomllib
from pathlib import Path

import pytest
from helpers.browser import INSTALL_HINT, find_chromium, in_ci
from helpers.paths import PAPER
from helpers.study_files import SMALL_GRID

# ---- the paper's study ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def study():
    """The paper's study (studies/paper.toml). A module that needs another study defines its own
    ``study`` fixture, which takes precedence."""
    from explorer.inputs.study import load_study

    return load_study(PAPER)


# ---- small studies ----------------------------------------------------------------------------

#: two benders on a small grid, the two best designs confirmed by a 1 mm step and a 50 Hz sine
#: (4 simulations), the study's own gains and no bands
SMALL_STUDY = f"""
[study]
name = "small"
{SMALL_GRID}[tests]
steps = ["1 mm"]
sines = ["50 Hz"]
sine_cycles = 1
sine_settling_cycles = 1
[requirements]
rise_time_ms = "<= 7"
overshoot_pct = "<= 10"
phase_lag_deg_at_50Hz = "<= 1"
# the study's own gains and no bands (issue 11 has its own tests): a changed gain is a new run
[tuning]
mode = "fixed"
[unknowns]
enabled = false
# the top_k designs confirmed once: the closed loop has its own tests (tests/pipeline/test_stages_search.py)
[search]
enabled = false
"""

#: the best design of two benders on a small grid confirmed by one step of half the stroke: a
#: whole `explorer run` in seconds
ONE_STEP_STUDY = """
[study]
name = "small"
[design_space]
A_r0 = { min = "0.08 mm^2", max = "0.2 mm^2", n = 13 }
d = { min = "0.8 mm", max = "1.2 mm", n = 9 }
benders = ["CMBR08", "CMBR07"]
[ranking]
top_k = 1
[tests]
steps = ["50 %"]
sines = []
step_repeats = 1
[search]
enabled = false
[requirements]
"""


@pytest.fixture
def small_study_text():
    """The text of the small confirmation study (SMALL_STUDY)."""
    return SMALL_STUDY


@pytest.fixture
def small_study(tmp_path):
    """``small_study(extra="")``: the small confirmation study with ``extra`` appended, written
    to tmp_path/small.toml and loaded."""

    def make(extra=""):
        from explorer.inputs.study import load_study

        p = tmp_path / "small.toml"
        p.write_text(SMALL_STUDY + extra)
        return load_study(p)

    return make


@pytest.fixture
def one_step_study_file(tmp_path):
    """``one_step_study_file(extra="", name="small.toml")``: the path of the one-step study
    (ONE_STEP_STUDY) with ``extra`` appended, written into tmp_path."""

    def make(extra: str = "", name: str = "small.toml") -> Path:
        p = tmp_path / name
        p.write_text(ONE_STEP_STUDY + extra)
        return p

    return make


#: a coarse [datasheet] table (the defaults take ~120 simulations)
COARSE_DATASHEET = {
    "amplitudes": [5, 90],
    "frequencies": [5, 50, 200, 400],
    "refine": 1,
    "steps": [50, 100],
    "step_repeats": 1,
    "sweep_time": "0.2 s",
    "leakage_positions": [-50, 0, 50],
    "supply_factors": [1.0],
}


@pytest.fixture(scope="session")
def coarse_datasheet_study():
    """``coarse_datasheet_study(**ranking)``: the paper's study with a coarse [datasheet] table,
    one 1 mm step, the study's gains and the given [ranking] keys."""

    def make(**ranking):
        from explorer.inputs.study import study_from_dict

        data = tomllib.loads(PAPER.read_text())
        data["datasheet"] = dict(COARSE_DATASHEET)
        data.pop("optimise", None)
        data.pop("reference_designs", None)
        data["tests"] = {"steps": ["1 mm"], "sines": []}
        data["requirements"] = {"rise_time_ms": "<= 7"}
        data["tuning"] = {"mode": "fixed"}  # the study's gains: tuning (issue 11) costs ~20 s here
        data["ranking"] = {**data.get("ranking", {}), **ranking}
        return study_from_dict(data, str(PAPER), PAPER.parent)

    return make


# ---- headless Chromium ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def chromium():
    path = find_chromium()
    if path is None:
        if in_ci():
            pytest.fail(f"CI is set but {INSTALL_HINT}")
        pytest.skip(INSTALL_HINT)
    return path


@pytest.fixture(scope="module")
def shots():
    keep = os.environ.get("EXPLORER_SCREENSHOT_DIR")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        yield Path(keep)
    else:
        with tempfile.TemporaryDirectory(prefix="explorer-shots-") as d:
            yield Path(d)


def pytest_collection_modifyitems(config, items):
    """A test that takes the ``chromium`` fixture must be marked ``browser``: the default run
    leaves browser tests out by their mark, so an unmarked one would slip into it."""
    unmarked = [
        i.nodeid for i in items if "chromium" in i.fixturenames and i.get_closest_marker("browser") is None
    ]
    if unmarked:
        raise pytest.UsageError(
            "tests taking the chromium fixture without @pytest.mark.browser: " + ", ".join(unmarked)
        )
