"""The shipped JSON Schema and the study parsers accept the same keys, section for section.

``explorer/inputs/study/study.schema.json`` is generated from the sections' schema functions, and a
test (tests/inputs/test_study_schema.py) holds the shipped file equal to the generated one; the
custom sections' schemas are written beside their parsers, so nothing there tied a parser's
keys to its schema's. Here each table gets one key that no section knows: the parser's
message lists the keys it knows ("known: a, b, ..."), which must be the schema's properties.
Black box: the parser's own message, the schema as shipped.
"""

from __future__ import annotations

import json
import re

import pytest
from helpers.paths import ROOT

import explorer
from explorer.core.errors import ExplorerError

SCHEMA = json.loads((ROOT / "explorer" / "inputs" / "study" / "study.schema.json").read_text())
UNKNOWN = "qqqqqqqqqqqq"  # close to no key of any section: the message lists them all

#: tables whose keys are free-form: [requirements] takes any metric name (checked on its own below)
FREE_FORM = {"requirements"}

TABLES = [
    (name, f"[{name}]", sub["properties"])
    for name, sub in SCHEMA["properties"].items()
    if sub.get("type") == "object" and name not in FREE_FORM
]
TABLES += [
    (
        "optimise.requirements",
        "[optimise]\n[optimise.requirements]",
        SCHEMA["properties"]["optimise"]["properties"]["requirements"]["properties"],
    ),
    (
        "reference_designs",
        '[[reference_designs]]\nname = "r"\nA_r0 = "0.1 mm^2"\nd = "1 mm"\nbender = "CMBR08"',
        SCHEMA["properties"]["reference_designs"]["items"]["properties"],
    ),
]


def _known_keys(tmp_path, header: str) -> set[str]:
    p = tmp_path / "s.toml"
    p.write_text(f"{header}\n{UNKNOWN} = 1\n")
    with pytest.raises(ExplorerError) as exc:
        explorer.load_study(p)
    msg = str(exc.value)
    assert re.search(r"unknown (key|metric)", msg) and UNKNOWN in msg, msg
    m = re.search(r"known: (.*?)(?: \(append .*)?$", msg)
    assert m, msg
    return {k.strip() for k in m.group(1).split(",")}


@pytest.mark.parametrize("name,header,props", TABLES, ids=[t[0] for t in TABLES])
def test_parser_and_schema_know_the_same_keys(tmp_path, name, header, props):
    assert _known_keys(tmp_path, header) == set(props), name


@pytest.mark.slow
def test_requirements_schema_takes_the_parser_s_metrics(tmp_path):
    """[requirements]: its only fixed key (``defaults``) is the parser's, and every metric the
    parser knows is a bound the schema's additionalProperties accepts."""
    req = SCHEMA["properties"]["requirements"]
    assert set(req["properties"]) == {"defaults"}
    p = tmp_path / "s.toml"
    p.write_text('[requirements]\ndefaults = false\nrise_time_ms = "<= 7"\n')
    assert explorer.load_study(p) is not None
    metrics = _known_keys(tmp_path, "[requirements]")
    assert "rise_time_ms" in metrics and "q_null_lpm" in metrics
    jsonschema = pytest.importorskip("jsonschema")
    for metric in sorted(metrics):
        doc = {"requirements": {metric: "<= 1", f"{metric}_at_1mm": "<= 1"}}
        jsonschema.validate(doc, SCHEMA)
