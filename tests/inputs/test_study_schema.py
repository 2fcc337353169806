"""The study file's JSON Schema, made from the parser's own section definitions
(explorer.inputs.study.study_schema): it validates the paper's study, rejects unknown keys, covers
every section, and the shipped copy is the generated one."""

from __future__ import annotations

import json
import tomllib

import pytest
from helpers.paths import PAPER, ROOT

import explorer
from explorer.inputs.study import study_schema

SHIPPED_SCHEMA = ROOT / "explorer" / "inputs" / "study" / "study.schema.json"


# ---- JSON Schema ------------------------------------------------------------------------------

jsonschema = pytest.importorskip("jsonschema")


@pytest.fixture(scope="module")
def validator():
    schema = study_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_schema_validates_the_paper_study_and_its_resolved_form(validator):
    data = tomllib.loads(PAPER.read_text(encoding="utf-8"))
    assert [e.message for e in validator.iter_errors(data)] == []
    resolved = json.loads(json.dumps(explorer.load_study(PAPER).resolved()))
    assert [e.message for e in validator.iter_errors(resolved)] == []


@pytest.mark.parametrize(
    "extra, where",
    [
        ('[main_stage]\nspool_diametre = "7 mm"\n', "main_stage"),  # unknown key of a section
        ('[desing_space]\nbenders = "all"\n', None),  # unknown section
        ('[optimise]\nobjektive = "min_d"\n', "optimise"),
        ('[tests]\nstep = ["1 mm"]\n', "tests"),
        ('[requirements]\nrise_time_s = "<= 7"\n', "requirements"),  # not a metric name
    ],
)
def test_schema_rejects_unknown_keys(validator, extra, where):
    text = PAPER.read_text(encoding="utf-8")
    data = tomllib.loads(text)
    bad = tomllib.loads(extra)
    for section, table in bad.items():
        data.setdefault(section, {}).update(table)
    errors = list(validator.iter_errors(data))
    assert errors, "the schema accepted an unknown key"
    # and the parser refuses the same study, naming the key
    with pytest.raises(explorer.StudyError):
        from explorer.inputs.study import study_from_dict

        study_from_dict(data, "bad.toml", PAPER.parent)


def test_every_section_of_the_parser_is_in_the_schema():
    from explorer.inputs.study import study_sections

    assert set(study_schema()["properties"]) == {spec.name for _, spec in study_sections()}


def test_shipped_schema_is_the_generated_one():
    """explorer/inputs/study/study.schema.json (in the wheel, for editors) is what `explorer schema`
    prints; after adding a section or key regenerate it:
    ``explorer schema > explorer/inputs/study/study.schema.json``."""
    assert json.loads(SHIPPED_SCHEMA.read_text(encoding="utf-8")) == study_schema()
