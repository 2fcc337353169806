"""Section [search]: defaults, the values allowed, one-line errors, the resolved form and the schema."""

from __future__ import annotations

import pytest

from explorer.core.errors import StudyError
from explorer.inputs.study import default_study, study_from_dict, study_schema


def test_defaults():
    s = default_study().search
    assert (s.enabled, s.budget, s.round_size, s.max_rounds, s.seed, s.surrogate) == (
        True,
        10000,
        6,
        20,
        0,
        "gp",
    )


def test_values_and_round_trip():
    st = study_from_dict(
        {"search": {"budget": 500, "round_size": 3, "surrogate": "trees", "enabled": False}}, "x.toml"
    )
    assert (st.search.budget, st.search.round_size, st.search.surrogate, st.search.enabled) == (
        500,
        3,
        "trees",
        False,
    )
    again = study_from_dict(st.resolved(), "y.json")
    assert again.search == st.search


@pytest.mark.parametrize(
    "table, message",
    [
        ({"budget": 0}, "x.toml [search].budget: 0 must be a whole number >= 1"),
        ({"round_size": 2.5}, "x.toml [search].round_size: 2.5 must be a whole number >= 1"),
        ({"seed": -1}, "x.toml [search].seed: -1 must be a whole number >= 0"),
        (
            {"surrogate": "svm"},
            "x.toml [search].surrogate: 'svm' is not allowed; choose one of 'gp', 'trees'",
        ),
        ({"enabled": "yes"}, "x.toml [search].enabled: 'yes' must be true or false"),
        ({"budjet": 5}, "x.toml [search]: unknown key 'budjet'; did you mean 'budget'?"),
    ],
)
def test_errors_are_one_line(table, message):
    with pytest.raises(StudyError) as e:
        study_from_dict({"search": table}, "x.toml")
    assert str(e.value) == message


def test_schema():
    props = study_schema()["properties"]["search"]["properties"]
    assert set(props) == {"enabled", "budget", "round_size", "max_rounds", "seed", "surrogate"}
    assert props["surrogate"]["enum"] == ["gp", "trees"]
