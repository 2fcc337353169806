"""The model's parameter sections (explorer.inputs.study.model, _section): read from their
dataclasses' field metadata, in engineering units."""

import pytest

from explorer.physics.transient import Amplifier, Controller, Pilot


def test_study_loader_reads_sections_in_engineering_units():
    """The lead's loader converts unit strings with the field metadata: 9 V/mm -> 9000 V/m."""
    from explorer.inputs.study import parse_dataclass_section

    c = parse_dataclass_section(
        Controller,
        {"K_p": "9 V/mm", "K_I": "450 V/(mm*s)", "K_D": "0.012 V*s/mm", "split": "output"},
        "<test>",
        "controller",
    )
    assert c.K_p == pytest.approx(Controller().K_p)
    assert c.K_I == pytest.approx(Controller().K_I)
    assert c.K_D == pytest.approx(Controller().K_D)
    p = parse_dataclass_section(
        Pilot, {"r": "1 um", "K_stop": "100 N/um", "spool_end_stop": False}, "<test>", "pilot"
    )
    assert p.r == pytest.approx(1e-6) and p.K_stop == pytest.approx(1e8) and p.spool_end_stop is False
    a = parse_dataclass_section(Amplifier, {"capacitance": "3480 nF"}, "<test>", "amplifier")
    assert a.slew_rate == pytest.approx(1.0 / 3.48e-6)
