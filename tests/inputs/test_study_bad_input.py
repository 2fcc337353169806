"""Bad input in a study file: refused or warned about in one line naming the value, in every
command that loads the study and in the API; never a raw numpy warning, never "nan"."""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import pytest

from explorer.core.errors import StudyError, StudyWarning
from explorer.inputs.study import load_study

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "studies" / "paper.toml"


def _study(tmp_path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _paper_with(tmp_path, old: str, new: str) -> Path:
    text = PAPER.read_text(encoding="utf-8")
    assert old in text
    return _study(tmp_path, text.replace(old, new, 1))


def _cli(argv, capsys):
    from explorer.cli.commands import main

    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def _has_nan(text: str) -> bool:
    return re.search(r"\bnan\b", text, re.I) is not None


EMPTY_MESSAGE = "a study needs at least [main_stage]; the paper's study is studies/paper.toml"


@pytest.mark.parametrize("text", ["", "\n# only a comment\n"])
def test_a_study_with_no_table_is_refused(tmp_path, capsys, text):
    path = _study(tmp_path, text)
    with pytest.raises(StudyError, match=r"needs at least \[main_stage\]"):
        load_study(path)
    code, out, err = _cli(["evaluate", path, "--bender", "CMBR08", "--Ar0", "0.1", "--d", "1"], capsys)
    assert code == 2 and EMPTY_MESSAGE in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "old, new, shown",
    [
        ('spool_diameter = "7 mm"', 'spool_diameter = "7 furlongs"', "spool_diameter = 1.41e+06 mm"),
        ('damping = "10 N*s/m"', 'damping = "10000 N*s/m"', "damping = 1e+04 N·s/m"),
        ('supply_pressure = "210 bar"', 'supply_pressure = "2000 bar"', "supply_pressure = 2e+03 bar"),
    ],
)
def test_a_quantity_far_outside_its_range_is_warned_about_in_one_line(tmp_path, capsys, old, new, shown):
    # 7 furlongs = 7 * 201.168 m = 1408 m: the value the warning names, in mm
    assert f"{7 * 201.168e3:.3g}" == "1.41e+06"
    path = _paper_with(tmp_path, old, new)
    with pytest.warns(StudyWarning, match=shown.replace("+", r"\+")):
        load_study(path)
    code, out, err = _cli(["evaluate", path, "--bender", "CMBR08", "--Ar0", "0.1", "--d", "1"], capsys)
    lines = [ln for ln in err.splitlines() if "warning" in ln]
    assert len(lines) == 1 and shown in lines[0] and "check its unit" in lines[0], err
    assert "Warning:" not in err and ".py" not in err  # no raw warning with a source path


def test_the_papers_study_gives_no_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_study(PAPER)
        load_study(ROOT / "studies" / "large_spool.toml")


@pytest.mark.parametrize(
    "key, why",
    [
        ("rise_time_ms_at_2mm", "no test '2mm'"),
        ("rise_time_ms_at_50Hz", "a sine test does not report 'rise_time_ms'"),
    ],
)
def test_a_requirement_naming_a_test_the_study_lacks_is_an_error_in_every_command(tmp_path, capsys, key, why):
    path = _paper_with(tmp_path, "[requirements]\n", f'[requirements]\n{key} = "<= 5"\n')
    with pytest.raises(StudyError, match=why):
        load_study(path)
    for argv in (
        ["evaluate", path, "--bender", "CMBR08", "--Ar0", "0.1", "--d", "1"],
        ["maps", path, "--out", tmp_path / "maps"],
        ["run", path, "--out", tmp_path / "run", "--no-confirm"],
    ):
        code, out, err = _cli(argv, capsys)
        assert code == 2 and f"[requirements].{key}" in err and why in err, (argv, err)
    assert not (tmp_path / "maps").exists() and not (tmp_path / "run").exists()


def test_a_hysteresis_that_would_give_no_null_leakage_is_refused(tmp_path, capsys):
    """bw_beta = 1e300 1/V made eq (24)'s remnant NaN, and q_null_lpm null in every output."""
    path = _paper_with(tmp_path, "[tuning]\n", '[pilot]\nbw_beta = "1e300 1/V"\n\n[tuning]\n')
    with pytest.raises(StudyError, match=r"\[pilot\].*bw_beta = 1e\+300 1/V"):
        load_study(path)
    code, out, err = _cli(["evaluate", path, "--bender", "CMBR08", "--Ar0", "0.1", "--d", "1"], capsys)
    assert code == 2 and "diverges" in err and not _has_nan(err)


def test_no_operating_point_at_all_reads_in_words_without_a_numpy_warning(tmp_path):
    """A damping of 10 000 N·s/m needs more than p_P - p_T (v_max C = 2500 N against 210 bar on
    38.5 mm², 808 N): no A_r0 has an operating point; no RuntimeWarning, no "nan" in the message."""
    from explorer.analysis.survey.diagnosis import no_feasible_diagnosis
    from explorer.analysis.survey.study_survey import run_study

    path = _paper_with(tmp_path, 'damping = "10 N*s/m"', 'damping = "10000 N*s/m"')
    assert 0.25 * 1e4 > 209e5 * math.pi * 7e-3**2 / 4  # the independent check of "no A_r0 at all"
    with pytest.warns(StudyWarning):
        study = load_study(path)
    with pytest.warns(StudyWarning):  # Study.replace checks the study again
        study = study.replace(
            design_space={
                "A_r0": {"min": "0.05 mm^2", "max": "0.4 mm^2", "n": 5},
                "d": {"min": "0.4 mm", "max": "1.6 mm", "n": 4},
            }
        )
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        assert math.isnan(study.stage().A_r0_min)
        text = no_feasible_diagnosis(run_study(study))
    assert not _has_nan(text) and "no A_r0 gives an operating point" in text


@pytest.mark.slow  # a run of the whole (coarse) study through the command line, with the optimiser
def test_run_with_an_implausible_damping_prints_no_raw_warning_and_no_nan(tmp_path, capsys):
    text = PAPER.read_text(encoding="utf-8").replace('damping = "10 N*s/m"', 'damping = "10000 N*s/m"')
    text = text.replace('n = 141, scale = "lin"', 'n = 8, scale = "lin"').replace(
        'n = 121, scale = "lin"', 'n = 6, scale = "lin"'
    )
    path = _study(tmp_path, text)
    code, out, err = _cli(["run", path, "--out", tmp_path / "o", "--no-confirm"], capsys)
    assert code == 4  # valid study, no feasible design
    assert "RuntimeWarning" not in out + err and not _has_nan(out + err)
    assert "damping = 1e+04 N·s/m" in err
