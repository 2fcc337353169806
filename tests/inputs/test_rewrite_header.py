"""The calibrated study's rewrite: a header comment together with a new [study] name (the
normal case of a calibration with an undetermined parameter), on the shipped study file."""

import tomllib
from pathlib import Path

from explorer.inputs.study.rewrite import study_toml_with

ROOT = Path(__file__).resolve().parents[2]


def test_header_and_name_on_the_paper_study():
    original = (ROOT / "studies" / "paper.toml").read_text()
    text = study_toml_with(
        original,
        {("controller", "filter_coefficient"): "4321 1/s"},
        name="paper_calibrated",
        header="calibration: not determined by the data, kept at the study's value: xi\nsecond line",
        tag="calibrated",
    )
    assert text.startswith(
        "# calibration: not determined by the data, kept at the study's value: xi\n# second line\n"
    )
    parsed, before = tomllib.loads(text), tomllib.loads(original)
    assert parsed["study"]["name"] == "paper_calibrated"
    assert parsed["controller"]["filter_coefficient"] == "4321 1/s"
    # everything else as the original: only the two keys changed
    before["study"]["name"] = "paper_calibrated"
    before.setdefault("controller", {})["filter_coefficient"] = "4321 1/s"
    assert parsed == before
    assert "# The paper's study" in text  # the user's comments kept


def test_header_on_a_file_without_a_study_table():
    text = study_toml_with('[oil]\ndensity = "850 kg/m^3"\n', {}, name="x", header="h")
    assert text.startswith("# h\n")
    assert tomllib.loads(text) == {"oil": {"density": "850 kg/m^3"}, "study": {"name": "x"}}
