"""Parameters of the full model (explorer.physics.transient.model_params): every field
documented, the paper's Table 4 defaults."""

import dataclasses
import math

import pytest

from explorer.physics.transient import Amplifier, Controller, Pilot, Solver

SECTIONS = (Pilot, Amplifier, Controller, Solver)


@pytest.mark.parametrize("cls", SECTIONS)
def test_every_field_is_documented(cls):
    for f in dataclasses.fields(cls):
        md = f.metadata
        assert md.get("doc"), f"{cls.__name__}.{f.name} has no doc"
        if "choices" in md:
            assert f.default in md["choices"]
        elif not isinstance(f.default, bool):
            assert "unit" in md and "symbol" in md, f"{cls.__name__}.{f.name}"


def test_paper_defaults():
    """Table 4 values as printed (SI)."""
    p, a, c = Pilot(), Amplifier(), Controller()
    assert (p.m0, p.C_rb, p.K_stop, p.C_stop, p.r) == (0.020, 26.0, 1e8, 500.0, 1e-6)
    assert p.V0 == pytest.approx(math.pi * 3e-3**2 / 4 * 40e-3)
    assert (a.omega_n, a.xi, a.K_a, a.I_max, a.V_max) == (1400.0, 1.5, 20.0, 1.0, 100.0)
    assert a.capacitance == pytest.approx(3480e-9)
    # 9 V/mm, 450 V/(mm s), 0.012 V s/mm, 5 V
    assert (c.K_p, c.K_I, c.K_D, c.u_max) == (9000.0, 450e3, 12.0, 5.0)
    assert c.split == "error" and c.anti_windup == "none"
