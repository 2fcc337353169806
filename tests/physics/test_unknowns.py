"""The unknowns of the full model (explorer.physics.unknowns): ranges hold the model's defaults,
apply/nominal are inverse, bad names are refused."""

import dataclasses
import math

import pytest

from explorer.physics.params import Oil
from explorer.physics.transient.model_params import Amplifier, Controller, Pilot
from explorer.physics.unknowns import (
    DEFAULT_UNKNOWNS,
    Unknown,
    apply_unknowns,
    nominal_values,
    unknown_by_name,
)

DEFAULTS = {"controller": Controller(), "pilot": Pilot(), "amplifier": Amplifier(), "oil": Oil()}


def test_defaults_cover_the_issue_list_and_hold_the_model_defaults():
    names = {u.name for u in DEFAULT_UNKNOWNS}
    assert names == {
        "filter_coefficient",
        "bw_dv",
        "bw_beta",
        "bw_delta",
        "xi",
        "omega_n",
        "bulk_modulus",
        "air_fraction",
    }
    for u in DEFAULT_UNKNOWNS:
        value = getattr(DEFAULTS[u.section], u.attribute)
        assert u.low <= value <= u.high, u.name
        assert u.source, u.name
        assert 0.0 <= u.to_unit(value) <= 1.0
        assert math.isclose(u.from_unit(u.to_unit(value)), value, rel_tol=1e-12)


def test_log_scale_midpoint_is_geometric():
    u = Unknown("n", "controller.filter_coefficient", 100.0, 10000.0, "1/s", "log")
    assert math.isclose(u.from_unit(0.5), 1000.0, rel_tol=1e-12)


class _Sys:
    """A stand-in with TransientSystem's with_ protocol (section__field=value)."""

    def __init__(self, **sections):
        self.__dict__.update(sections)

    def with_(self, **kw):
        new = dict(self.__dict__)
        for k, v in kw.items():
            sec, name = k.split("__")
            new[sec] = dataclasses.replace(new[sec], **{name: v})
        return _Sys(**new)


def test_apply_and_nominal_are_inverse():
    s = _Sys(**DEFAULTS)
    nominal = nominal_values(s)
    assert nominal["filter_coefficient"] == Controller().filter_coefficient
    assert nominal["bulk_modulus"] == Oil().bulk_modulus
    moved = apply_unknowns(s, {"xi": 1.3, "bulk_modulus": 1.7e9})
    assert moved.amplifier.xi == 1.3 and moved.oil.bulk_modulus == 1.7e9
    assert nominal_values(moved)["omega_n"] == nominal["omega_n"]
    assert nominal_values(apply_unknowns(moved, nominal)) == nominal


def test_bad_names_and_ranges_are_refused():
    with pytest.raises(ValueError, match="allowed"):
        apply_unknowns(_Sys(**DEFAULTS), {"no_such": 1.0})
    with pytest.raises(ValueError, match="allowed"):
        unknown_by_name("no_such")
    with pytest.raises(ValueError):
        Unknown("x", "oil.bulk_modulus", 2.0, 1.0, "Pa")
    with pytest.raises(ValueError):
        Unknown("x", "oil.bulk_modulus", 0.0, 1.0, "Pa", "log")
