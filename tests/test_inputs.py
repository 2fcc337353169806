"""Bad study files and bad catalogs give one clear error naming file, field, value, what is allowed."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

import explorer
from explorer.core.errors import CatalogError, StudyError

PAPER = Path(__file__).resolve().parent.parent / "studies" / "paper.toml"


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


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
        # tests/test_requirements.py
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


def test_unknown_bender_lists_known(tmp_path):
    p = write(tmp_path, '[design_space]\nbenders = ["CMBR08", "CMBR06"]\n')
    with pytest.raises(CatalogError) as exc:
        explorer.load_study(p)
    msg = str(exc.value)
    assert "'CMBR06'" in msg and "[design_space].benders" in msg and "CMBR08" in msg and str(p) in msg


def test_bad_design_values_in_the_api():
    study = explorer.default_study()
    for kw in ({"d": "-1 mm"}, {"d": 0.0}, {"A_r0": "0 mm^2"}, {"x0": "-1 um"}):
        args = {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08", **kw}
        with pytest.raises(StudyError, match="must be"):
            explorer.evaluate(study, **args)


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


CATALOG_HEADER = "model,L_max_um,F_b_max_N,k_rb_N_per_um\n"


@pytest.mark.parametrize(
    "body, fragments",
    [
        ("model,L_max_um,F_b_max_N\nA,10,10\n", ["missing column 'k_rb_N_per_um'"]),
        (CATALOG_HEADER + "A,-10,10,0.3\n", ["row 2", "'L_max_um'", "'-10'", "> 0"]),
        (CATALOG_HEADER + "A,10,10,0.3\nA,20,10,0.3\n", ["row 3", "duplicate model 'A'", "row 2"]),
        (CATALOG_HEADER + "A,10,ten,0.3\n", ["row 2", "'F_b_max_N'", "'ten' is not a number"]),
        (CATALOG_HEADER + "A,10,10\n", ["row 2", "3 cells"]),
        (CATALOG_HEADER, ["no bender rows"]),
    ],
)
def test_bad_catalogs(tmp_path, body, fragments):
    c = write(tmp_path, body, "benders.csv")
    with pytest.raises(CatalogError) as exc:
        explorer.load_catalog(c)
    msg = str(exc.value)
    assert str(c) in msg
    for f in fragments:
        assert f in msg, (f, msg)


def test_study_names_its_catalog_relative_to_itself(tmp_path):
    from explorer.cli import resolved_study_json

    write(tmp_path, CATALOG_HEADER + "MINE,150,45,0.30\n", "benders.csv")
    s = explorer.load_study(write(tmp_path, '[design_space]\ncatalog = "benders.csv"\nbenders = ["MINE"]\n'))
    assert s.benders.names == ["MINE"] and s.benders["MINE"].k_rb == pytest.approx(0.30e6)
    # the resolved study names the catalog absolutely: it reruns from another directory
    other = tmp_path / "out"
    other.mkdir()
    (other / "study.json").write_text(resolved_study_json(s))
    assert explorer.load_study(other / "study.json").content_hash() == s.content_hash()
    bad = write(tmp_path, '[design_space]\ncatalog = "missing.csv"\n', "t.toml")
    with pytest.raises(CatalogError, match="missing.csv"):
        explorer.load_study(bad)


def test_bundled_catalog_comes_from_the_package():
    """The default catalog loads through the package (so from an installed wheel too)."""
    from explorer.inputs.catalog import default_catalog_path

    cat = explorer.load_catalog()
    assert cat.names == ["CMBR02", "CMBR03", "CMBR04", "CMBR05", "CMBR07", "CMBR08"]
    assert cat["CMBR08"].k_rb == pytest.approx(0.34e6) and cat["CMBR08"].K_dv == pytest.approx(0.39)
    assert default_catalog_path().is_file()


def run_cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "explorer.cli", *map(str, args)], capture_output=True, text=True, cwd=cwd
    )


def test_cli_run_writes_outputs(tmp_path):
    out = tmp_path / "out"
    r = run_cli("run", PAPER, "--out", out)
    assert r.returncode == 0, r.stderr
    import pandas as pd

    ranked = pd.read_csv(out / "ranked.csv")
    for col in [
        "A_r0_mm2",
        "d_mm",
        "bender",
        "x0_mm",
        "x_max_mm",
        "p_l_bar",
        "p_r_bar",
        "qvr_max_lpm",
        "F_flow0_N",
        "stroke_margin_um",
        "force_margin_N",
        "meter_ratio",
        "q_null_lpm",
        "Q_max_lpm",
        "feasible",
        "violated",
        "pareto_rank",
    ]:
        assert col in ranked.columns
    resolved = json.loads((out / "study.json").read_text())
    assert len(resolved["hash"]) == 64
    assert "feasible" in r.stdout and str(out / "ranked.csv") in r.stdout
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_cli_evaluate_json_contract():
    r = run_cli("evaluate", PAPER, "--Ar0", "0.1", "--d", "1.0", "--bender", "CMBR08", "--json")
    assert r.returncode == 0, r.stderr
    rec = json.loads(r.stdout)
    for key in [
        "A_r0_mm2",
        "d_mm",
        "bender",
        "x0_mm",
        "x_max_mm",
        "p_l_bar",
        "p_r_bar",
        "qvr_max_lpm",
        "F_flow0_N",
        "stroke_margin_um",
        "force_margin_N",
        "meter_ratio",
        "q_null_lpm",
        "Q_max_lpm",
        "feasible",
        "violated",
    ]:
        assert key in rec
    assert rec["feasible"] is True and rec["violated"] == []
    assert abs(rec["x_max_mm"] - 0.05406) <= 0.000005


@pytest.mark.parametrize(
    "args, fragment",
    [
        (("evaluate", PAPER, "--Ar0", "0.1", "--d", "1.0", "--bender", "CMBR06"), "unknown bender 'CMBR06'"),
        (("run", "no/such/study.toml"), "not found"),
        (("catalog", "--catalog", "no/such.csv"), "not found"),
    ],
)
def test_cli_errors_are_one_line(tmp_path, args, fragment):
    r = run_cli(*args, cwd=tmp_path)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and fragment in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_cli_bad_study_writes_nothing(tmp_path):
    bad = write(tmp_path, '[main_stage]\nspool_diameter = "7 bar"\n')
    out = tmp_path / "out"
    r = run_cli("run", bad, "--out", out)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert not out.exists()
