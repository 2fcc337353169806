"""Section [optimise] (explorer.inputs.study.optimise): parsing, bounds, benders checked at load,
seated_at_null."""

from __future__ import annotations

import dataclasses

import pytest

import explorer
from explorer.analysis.optimise import parse_optimise_section
from explorer.core.errors import CatalogError, StudyError, UnitError
from explorer.core.units import DISPLAY_FACTOR

MM, UM, MM2, LPM = (DISPLAY_FACTOR[k] for k in ("mm", "um", "mm2", "lpm"))


def test_parse_optimise_section():
    spec = parse_optimise_section(
        {
            "objective": "min_d",
            "points": 50,
            "requirements": {
                "qvr_max": "1.2 L/min",
                "stroke_margin": "5 um",
                "d_min": "0.6 mm",
                "fail_safe": True,
                "benders": ["CMBR08"],
            },
        },
        "s.toml",
    )
    r = spec.reqs
    assert spec.objective == "min_d" and spec.points == 50
    assert r.qvr_max == pytest.approx(1.2 / LPM) and r.stroke_margin == pytest.approx(5e-6)
    assert r.d_min == pytest.approx(6e-4) and r.benders == ("CMBR08",) and r.fail_safe is True
    assert parse_optimise_section(dataclasses.asdict(spec), "again") == spec  # resolved round trip
    with pytest.raises(
        StudyError, match=r"s\.toml \[optimise\]: unknown key 'objectve'; did you mean 'objective'"
    ):
        parse_optimise_section({"objectve": "min_d"}, "s.toml")
    with pytest.raises(StudyError, match="did you mean 'qvr_max'"):
        parse_optimise_section({"requirements": {"qvr_mx": "1 L/min"}}, "s.toml")
    with pytest.raises(UnitError):
        parse_optimise_section({"requirements": {"qvr_max": "1 mm"}}, "s.toml")
    with pytest.raises(StudyError, match="did you mean 'stroke_margin'"):
        parse_optimise_section({"objective": "stroke_margn"}, "s.toml")
    with pytest.raises(StudyError, match="d_min"):
        parse_optimise_section({"requirements": {"d_min": "1 mm", "d_max": "0.5 mm"}}, "s.toml")


def test_parse_seated_at_null():
    spec = parse_optimise_section({"requirements": {"seated_at_null": True}}, "s.toml")
    assert spec.reqs.seated_at_null is True and "seated_at_null = true" in spec.reqs.describe()
    assert parse_optimise_section({"requirements": spec.reqs.to_table()}, "again") == spec
    assert parse_optimise_section({}, "s.toml").reqs.seated_at_null is None
    with pytest.raises(StudyError, match="seated_at_null.*true or false"):
        parse_optimise_section({"requirements": {"seated_at_null": "yes"}}, "s.toml")
    with pytest.raises(StudyError, match="did you mean 'seated_at_null'"):
        parse_optimise_section({"requirements": {"seated_at_nul": True}}, "s.toml")


@pytest.mark.parametrize(
    "points, ok",
    [(9223372036854775807, False), (10000000, False), (2001, False), (2000, True), (2, True), (1, False)],
)
def test_optimise_points_bounded(tmp_path, points, ok):
    """Defect 4: ``[optimise] points = 9223372036854775807`` was an IndexError, 10000000 hung."""
    p = tmp_path / "s.toml"
    p.write_text(f"[optimise]\npoints = {points}\n")
    if ok:
        assert explorer.load_study(p).optimise.points == points
    else:
        with pytest.raises(StudyError, match="from 2 to 2000"):
            explorer.load_study(p)


def test_optimise_benders_checked_at_load(tmp_path):
    """Defect 5: ``[optimise.requirements] benders = ["CMBR99"]`` passed load; ``run`` simulated
    first, then failed without naming the file."""
    p = tmp_path / "s.toml"
    p.write_text('[optimise]\n[optimise.requirements]\nbenders = ["CMBR99"]\n')
    with pytest.raises(CatalogError) as exc:
        explorer.load_study(p)
    msg = str(exc.value)
    assert (
        str(p) in msg and "[optimise.requirements].benders" in msg and "'CMBR99'" in msg and "CMBR08" in msg
    )
