"""The simplified model against the paper's Table 3 and eq (5), to the printed digits.

Tamburrano et al., Energies 2020, 13, 2267, Table 3: A_r0 = 0.1 mm², d = 1 mm, CMBR08 give
x_max = 0.05406 mm, x0 = 0.05793 mm, (q_v,r)_max = 1.190 L/min, p_l = 129.6 bar,
p_r = 119.4 bar; the flow force at x = 0 is 16.4 N; Q_max = 65.8 L/min.
Tolerances are half a unit of the last printed digit.
"""

import math

import numpy as np
import pytest

import explorer
from explorer.physics import simplified as sm
from explorer.physics.constraints import Stage, evaluate_arrays

TABLE3 = {  # column: (printed value, half a unit of the last printed digit)
    "x_max_mm": (0.05406, 0.000005),
    "x0_mm": (0.05793, 0.000005),
    "qvr_max_lpm": (1.190, 0.0005),
    "p_l_bar": (129.6, 0.05),
    "p_r_bar": (119.4, 0.05),
    "F_flow0_N": (16.4, 0.05),
    "Q_max_lpm": (65.8, 0.05),
}


@pytest.fixture(scope="module")
def paper_design():
    study = explorer.load_study("studies/paper.toml")
    return explorer.evaluate(
        study, A_r0="0.1 mm^2", d="1 mm", bender="CMBR08", x0="fail-safe"
    )  # the paper's own x0


@pytest.mark.parametrize("column", list(TABLE3))
def test_table3_printed_digits(paper_design, column):
    printed, half_digit = TABLE3[column]
    assert abs(paper_design[column] - printed) <= half_digit, (column, paper_design[column])


def test_paper_design_is_feasible(paper_design):
    assert paper_design["feasible"] and paper_design["violated"] == []


def test_independent_closed_form():
    """Eqs (27)-(30), (34) written out by hand here, independently of the package's functions."""
    A_s = math.pi * 0.007**2 / 4
    pP, pT, rho, CD = 210e5, 1e5, 851.0, 0.7
    A_r0, d, v = 0.1e-6, 1e-3, 0.25
    pl = pP - rho / 2 * (v * A_s / (CD * A_r0)) ** 2
    dF = CD**2 * 0.010 * 0.001 * (pP - pT) * math.cos(math.radians(69)) + 10 * v
    pr = pl - dF / A_s
    q = v * A_s + CD * A_r0 * math.sqrt(2 * (pP - pr) / rho)
    xm = q / (CD * math.pi * d * math.sqrt(2 * (pr - pT) / rho))
    x0 = 1.2 * math.pi * d**2 / 4 * (pP - pT) / 340e3
    o = evaluate_arrays(Stage(), A_r0, d, 115e-6, 39.0, 340e3, x0)
    # same arithmetic in another order: agreement to rounding
    np.testing.assert_allclose([o["p_l"], o["p_r"], o["qvr_max"], o["x_max"]], [pl, pr, q, xm], rtol=1e-12)


def test_rounded_spool_area_misses_table3():
    """docs/model.md: Table 3 follows only from the unrounded A_s; the printed 38.5 mm² moves x_max
    off its printed digit (0.05409 mm against 0.05406 mm)."""
    from explorer.physics.params import MainStage

    stage = Stage(main_stage=MainStage(spool_end_area=38.5e-6))
    o = evaluate_arrays(stage, 0.1e-6, 1e-3, 115e-6, 39.0, 340e3, 0.0)
    printed, half_digit = TABLE3["x_max_mm"]
    assert abs(o["x_max"] * 1e3 - printed) > half_digit


def test_recomputed_stiffness_gives_the_other_x0():
    """docs/model.md: 39 N / 115 µm gives x0 = 0.05808 mm, not Table 3's 0.05793 mm."""
    x0 = sm.x0_failsafe_eq34(1e-3, 39.0 / 115e-6, 210e5, 1e5) * 1e3
    assert abs(x0 - 0.05808) <= 0.000005


def test_null_leakage_is_a_few_hundredths(paper_design):
    """The point of the design (docs/model.md): a few hundredths of a L/min at null, per valve."""
    assert 0.01 < paper_design["q_null_lpm"] < 0.05
