"""Study files (explorer.inputs.study): bad files give one clear error naming file, field, value
and what is allowed; units convert; the defaults are the paper's; the resolved study round-trips;
damaged files (BOM, deep nesting, pseudo-files, FIFOs) are read or refused in one line."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from helpers.paths import PAPER
from helpers.study_files import write

import explorer
from explorer.core.errors import StudyError, UnitError


@pytest.mark.parametrize(
    "text, fragments",
    [
        ('[main_stage]\nspool_diameter = "7 bar"\n', ["[main_stage].spool_diameter", "7 bar", "m"]),
        ("[main_stage]\nspool_diameter = 7\n", ["[main_stage].spool_diameter", "no unit"]),
        ('[main_stage]\nspool_diamter = "7 mm"\n', ["unknown key 'spool_diamter'", "spool_diameter"]),
        ('[main_stag]\nspool_diameter = "7 mm"\n', ["unknown section [main_stag]", "main_stage"]),
        ('[operating_point]\nsupply_pressure = "210 furlongs"\n', ["supply_pressure", "furlongs"]),
        ('[design_space]\nA_r0 = {min = "0.1 mm^2", max = "0.05 mm^2", n = 3}\n', ["A_r0", "below min"]),
        (
            '[design_space]\nd = {min = "0 mm", max = "1 mm", n = 3, scale = "log"}\n',
            ["log range", "min > 0"],
        ),
        (
            '[design_space]\nd = {min = "0.5 mm", max = "1 mm", n = 3, scale = "cubic"}\n',
            ["scale", "'lin' or 'log'"],
        ),
        ('[design_space]\nx0 = "failsafe"\n', ["x0", "fail-safe", "minimum"]),
        ('[design_space]\nx0 = {min = "-1 um", max = "10 um", n = 3}\n', ["x0", ">= 0"]),
        ("[ranking]\ntop_k = 0\n", ["top_k", ">= 1"]),
        ("[oil]\ndischarge_coefficient = 1.7\n", ["discharge_coefficient", "(0, 1]"]),
        ("[main_stage\n", ["not valid TOML"]),
        ('[main_stage]\nmass = "0 g"\n', ["[main_stage].mass", "> 0"]),
        ('[controller]\nfilter_coefficient = "0 1/s"\n', ["[controller].filter_coefficient", "> 0"]),
        ("[solver]\nrtol = -1e-6\n", ["[solver].rtol", "> 0"]),
        ("[constraints]\nfail_safe_factor = 0.5\n", ["fail_safe_factor", ">= 1"]),
        ('[design_space]\nd = {min = "0.5 mm", max = "1 mm", n = 1}\n', ["n = 1 but min != max"]),
        (
            '[design_space]\nA_r0 = {min = "0.05 mm^2", max = "0.4 mm^2", n = 100000000}\n',
            ["at most 1000000"],
        ),
        ('[study]\nname = "../../evil"\n', ["[study].name", "directory name"]),
        # [tests] lengths against the stroke and the tests [requirements] names are checked where the
        # tests run, not at load (issue 15: evaluate, optimise, maps never fail on them):
        # tests/inputs/test_study_requirements.py, tests/inputs/test_study_tests.py
    ],
)
def test_bad_study_values(tmp_path, text, fragments):
    p = write(tmp_path, text)
    with pytest.raises(StudyError) as exc:
        explorer.load_study(p)
    msg = str(exc.value)
    assert str(p) in msg
    for f in fragments:
        assert f in msg, (f, msg)


def test_missing_study_file(tmp_path):
    with pytest.raises(StudyError, match="not found"):
        explorer.load_study(tmp_path / "nope.toml")


def test_units_convert(tmp_path):
    p = write(
        tmp_path,
        '[main_stage]\nspool_diameter = "0.7 cm"\nflow_angle = "1.2042771838760873 rad"\n'
        '[operating_point]\nsupply_pressure = "21 MPa"\n',
    )
    s = explorer.load_study(p)
    assert s.main_stage.spool_diameter == pytest.approx(7e-3, rel=1e-12)
    assert s.operating_point.supply_pressure == pytest.approx(210e5, rel=1e-12)


def test_defaults_are_the_paper(tmp_path):
    s = explorer.load_study(write(tmp_path, "[main_stage]\n"))  # an empty file is refused
    ref = explorer.load_study(PAPER)
    assert s.main_stage == ref.main_stage and s.operating_point == ref.operating_point and s.oil == ref.oil


def test_resolved_study_round_trips(tmp_path):
    from explorer.cli import resolved_study_json

    s = explorer.load_study(PAPER)
    p = tmp_path / "study.json"
    p.write_text(resolved_study_json(s))
    again = explorer.load_study(p)
    assert again.content_hash() == s.content_hash()
    assert json.loads(p.read_text())["hash"] == s.content_hash()


def test_unit_error_in_a_study_names_file_and_field(tmp_path):
    """Defect 1 through the loader: the study file and the field are named."""
    p = tmp_path / "s.toml"
    p.write_text('[main_stage]\nspool_diameter = "7 mm / 0"\n')
    with pytest.raises(UnitError) as exc:
        explorer.load_study(p)
    assert str(p) in str(exc.value) and "spool_diameter" in str(exc.value)


# --- defects 3, 7, 15: the study file itself ------------------------------------------------


@pytest.mark.parametrize("depth", [100, 2000, 100000])
def test_deeply_nested_toml_is_one_line(tmp_path, depth):
    """Defect 3: a TOML array nested 2000 deep gave a RecursionError traceback."""
    p = tmp_path / "s.toml"
    p.write_text("[design_space]\nbenders = " + "[" * depth + "]" * depth + "\n")
    with pytest.raises(StudyError, match="nested") as exc:
        explorer.load_study(p)
    assert str(p) in str(exc.value)


def test_study_with_a_bom(tmp_path):
    """Defect 15: a UTF-8 BOM broke a study (``Invalid statement (at line 1, column 1)``)."""
    p = tmp_path / "s.toml"
    p.write_bytes(b"\xef\xbb\xbf" + b'[study]\nname = "bom"\n[main_stage]\nspool_diameter = "8 mm"\n')
    s = explorer.load_study(p)
    assert s.name == "bom" and s.main_stage.spool_diameter == pytest.approx(8e-3)


@pytest.mark.parametrize("path", ["/dev/zero", "/proc/self/environ"])
def test_study_path_to_a_pseudo_file(path):
    """Defect 12 for the study file itself: /dev/zero would be read until memory runs out."""
    with pytest.raises(StudyError, match="regular file"):
        explorer.load_study(path)


def test_study_path_to_a_fifo(tmp_path):
    fifo = tmp_path / "s.toml"
    os.mkfifo(fifo)
    code = (
        "import sys, explorer\n"
        "try:\n    explorer.load_study(sys.argv[1])\n"
        "except explorer.StudyError as e:\n    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code, str(fifo)], capture_output=True, text=True, timeout=60)
    assert "is a FIFO" in out.stdout, out.stderr


@pytest.mark.parametrize(
    "text, fragment",
    [
        ('[requirements]\nrise_tme_ms = "<= 7"\n', "did you mean 'rise_time_ms'"),
        ('[requirements]\nrise_time_ms = "about 7"\n', "write a bound"),
        ('[tests]\nsteps = ["1 bar"]\n', "[tests].steps[0]"),
        ('[tests]\nsine = ["50 Hz"]\n', "did you mean 'sines'"),
        ('[execution]\nbackend = "ray"\n', "'loky', 'serial' or 'dask'"),
    ],
)
def test_bad_pipeline_sections(tmp_path, text, fragment):
    p = tmp_path / "s.toml"
    p.write_text(text)
    with pytest.raises(StudyError) as exc:
        explorer.load_study(p)
    assert fragment in str(exc.value) and str(p) in str(exc.value)
