"""API of the full model: parameter sections, system construction, results, metrics
definitions on synthetic signals, time-history frame and figure."""

import dataclasses
import math
import types

import numpy as np
import pytest

from explorer.physics.params import MainStage, Oil, OperatingPoint
from explorer.physics.transient import (
    Amplifier,
    Controller,
    DemandTest,
    Pilot,
    SineTest,
    Solver,
    StepTest,
    simulate,
    system_from_study,
)
from explorer.physics.transient.metrics import sine_metrics, step_metrics
from explorer.physics.transient.paper import CMBR08, PAPER_DESIGN, paper_system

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


def test_system_from_study_namespace():
    study = types.SimpleNamespace(
        main_stage=MainStage(),
        operating_point=OperatingPoint(),
        oil=Oil(),
        pilot=Pilot(C_rb=30.0),
        amplifier=Amplifier(),
        controller=Controller(),
        solver=Solver(),
    )
    s = system_from_study(study, bender=CMBR08, **PAPER_DESIGN)
    assert s.pilot.C_rb == 30.0 and s.x_max == PAPER_DESIGN["x_max"]
    bare = types.SimpleNamespace(main_stage=MainStage(), operating_point=OperatingPoint(), oil=Oil())
    assert system_from_study(bare, bender=CMBR08, **PAPER_DESIGN).pilot == Pilot()
    with pytest.raises(ValueError, match="A_r0"):
        system_from_study(bare, bender=CMBR08, **{**PAPER_DESIGN, "A_r0": -1.0})


@pytest.fixture(scope="module")
def result():
    r = simulate(paper_system(), StepTest(0.5e-3, hold_time=10e-3, zero_time=10e-3, repeats=1))
    assert r.success, r.message
    return r


def test_result_frame_columns_and_units(result):
    df = result.to_frame()
    for col in (
        "t_ms",
        "X_ref_mm",
        "X_mm",
        "v_mps",
        "x_l_mm",
        "x_r_mm",
        "p_l_bar",
        "p_r_bar",
        "qv_l_lpm",
        "qv_r_lpm",
        "V_amp_l_V",
        "V_amp_r_V",
    ):
        assert col in df.columns
    h = result.history()
    np.testing.assert_allclose(df["X_mm"], h["X"] * 1e3)
    np.testing.assert_allclose(df["p_l_bar"], h["p_l"] * 1e-5)
    np.testing.assert_allclose(df["qv_r_lpm"], h["qv_r"] * 6e4)
    assert df["t_ms"].iloc[-1] == pytest.approx(20.0)
    assert df["X_ref_mm"].max() == pytest.approx(0.5)


def test_result_reports_every_parameter(result):
    p, u = result.parameters, result.units
    for cls, sec in zip(SECTIONS, ("pilot", "amplifier", "controller", "solver")):
        for f in dataclasses.fields(cls):
            assert f"{sec}.{f.name}" in p and f"{sec}.{f.name}" in u
    for key in (
        "oil.bulk_modulus",
        "oil.polytropic_index",
        "oil.air_fraction",
        "design.x_max",
        "bender.k_rb",
        "derived.p_null",
        "derived.p_cr_fixed_orifice",
    ):
        assert key in p
    assert result.parameters["initial_condition"] == "analytic null"


def test_step_metric_keys(result):
    for k in (
        "rise_time_ms",
        "overshoot_pct",
        "settling_time_ms",
        "steady_state_error_um",
        "x_open_max_mm",
        "x_open_max_l_mm",
        "x_open_max_r_mm",
        "v_max_mps",
        "qv_max_lpm",
        "q_null_lpm",
        "q_null_l_lpm",
        "q_null_r_lpm",
        "Q_setpoint_lpm",
        "hold_ripple_um",
    ):
        assert k in result.metrics
    # eq (5) at the mean held position X = 0.5 mm + steady-state error, with the default area
    # join b (|X| + c): C_D b (X + c) sqrt((p_P - p_T)/rho0); linear in X > 0, so the mean flow
    # is the flow at the mean position (0.2 %: the position ripples within the window)
    ms, op, oil = MainStage(), OperatingPoint(), Oil()
    X = 0.5e-3 + result.metrics["steady_state_error_um"] * 1e-6 + ms.radial_clearance
    Q = (
        oil.discharge_coefficient
        * ms.slot_width
        * X
        * math.sqrt((op.supply_pressure - op.tank_pressure) / oil.density)
    )
    assert result.metrics["Q_setpoint_lpm"] == pytest.approx(Q * 6e4, rel=0.002)


def test_step_metrics_on_a_first_order_response():
    """X = s (1 - exp(-t/tau)): rise to 90 % at tau ln 10, 2 % settling at tau ln 50, no
    overshoot; resolved to the 1 us sampling."""
    tau, s = 1e-3, 0.5e-3
    test = StepTest(s, hold_time=20e-3, zero_time=10e-3, repeats=1)
    t = np.linspace(0, test.duration, 30001)
    X = np.where(t < 20e-3, s * (1 - np.exp(-t / tau)), s * (1 - math.exp(-20)) * np.exp(-(t - 20e-3) / tau))
    z = np.zeros_like(t)
    h = {"X": X, "x_l": z, "x_r": z, "qv_l": z + 1e-6, "qv_r": z, "Q_main": z, "p_l": z, "p_r": z}
    m = step_metrics(t, h, test)
    assert m["rise_time_ms"] == pytest.approx(tau * math.log(10) * 1e3, abs=1e-3)
    assert m["settling_time_ms"] == pytest.approx(tau * math.log(50) * 1e3, abs=1e-3)
    assert m["overshoot_pct"] == 0.0
    assert m["fall_time_ms"] == pytest.approx(tau * math.log(10) * 1e3, abs=1e-3)
    assert m["q_null_lpm"] == pytest.approx(0.06)


def test_sine_metrics_on_a_known_response():
    """X = 0.5 A sin(w t - 30 deg) against A sin(w t): -6.02 dB and 30 deg of lag."""
    test = SineTest(100.0, amplitude=1e-3, cycles=3, settling_cycles=1, null_time=0.0)
    t = np.linspace(0, test.duration, 4001)
    w = 2 * math.pi * 100.0
    h = {"X": 0.5e-3 * np.sin(w * t - math.radians(30)) + 2e-6, "X_ref": 1e-3 * np.sin(w * t)}
    m = sine_metrics(t, h, test)
    assert m["amplitude_ratio_db"] == pytest.approx(20 * math.log10(0.5), abs=1e-4)
    assert m["phase_lag_deg"] == pytest.approx(30.0, abs=1e-3)
    assert m["X_mean_um"] == pytest.approx(2.0, abs=1e-3)


def test_sine_run_and_custom_demand():
    s = paper_system()
    r = simulate(s, SineTest(50.0, cycles=1, settling_cycles=1, null_time=0.0))
    assert r.success and {"phase_lag_deg", "amplitude_ratio_db"} <= set(r.metrics)
    assert 0 < r.metrics["phase_lag_deg"] < 90

    def ramp(t):
        return min(t / 10e-3, 1.0) * 0.4e-3

    ramp.duration = 15e-3
    q = simulate(s, ramp)
    assert q.success
    h = q.history()
    assert h["X_ref"][-1] == pytest.approx(0.4e-3)
    assert h["X"][-1] == pytest.approx(0.4e-3, abs=0.05e-3)
    assert simulate(s, DemandTest(ramp, 15e-3)).metrics["x_open_max_mm"] == pytest.approx(
        q.metrics["x_open_max_mm"]
    )
    with pytest.raises(TypeError):
        simulate(s, 3.0)


def test_time_history_figure_and_html(result, tmp_path):
    from explorer.plots.time_histories import time_history_figure, write_time_history_html

    fig = time_history_figure(result, title="0.5 mm step")
    names = {tr.name for tr in fig.data}
    assert {
        "demand X_ref",
        "spool X",
        "left valve x_l",
        "right valve x_r",
        "left p_l",
        "right p_r",
        "left q_v,l",
        "right q_v,r",
        "spool velocity",
    } <= names
    assert len(fig.layout.annotations) >= 5  # five panel titles
    fig2 = time_history_figure(result.to_frame(), title="frame")
    assert len(fig2.data) == len(fig.data)
    path = write_time_history_html(result, tmp_path / "step.html")
    text = path.read_text(encoding="utf-8")
    # plotly.js inlined once, packed (about 2 MB; explorer.plots.page), no external script: renders offline
    assert '<script src="http' not in text and "<script src='http" not in text
    assert len(text) > 1_500_000 and text.count('id="explorer-plotlyjs"') == 1 and "Plotly.newPlot" in text


def test_model_modules_do_not_import_plotly_or_pandas():
    import subprocess
    import sys

    code = (
        "import sys, explorer.physics.transient; from explorer.physics.transient.paper import paper_system; "
        "print('plotly' in sys.modules, 'pandas' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split()[0] == "False"
