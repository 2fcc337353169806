"""Public entry of the full transient model: build a system from a study and a design,
run a test bench on it, get metrics and a time history.

    >>> system = system_from_study(study, A_r0=1e-7, d=1e-3, bender=cmbr08,
    ...                            x0=5.793e-5, x_max=5.406e-5)
    >>> result = simulate(system, StepTest(step=1e-3))
    >>> result.metrics["rise_time_ms"], result.to_frame()

A failed or diverging run is data: ``success`` is False and ``message`` says why; nothing
is raised for a numerical failure.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
import types
from dataclasses import dataclass, field, fields

import numpy as np
from numba import njit

from explorer.core.errors import NUMERICAL_FAILURES
from explorer.core.interrupt import check as check_interrupt
from explorer.core.units import DISPLAY_FACTOR, parse_quantity
from explorer.physics.params import Bender, MainStage, Oil, OperatingPoint
from explorer.physics.transient import model as M
from explorer.physics.transient.benches import SineTest, StepTest, as_test
from explorer.physics.transient.metrics import common_metrics, sine_metrics, step_metrics
from explorer.physics.transient.model_params import Amplifier, Controller, Pilot, Solver, as_dict, units_of
from explorer.physics.transient.solver import STATUS_MESSAGES, rodas4, solve_scipy

__all__ = [
    "TransientSystem",
    "TransientResult",
    "system_from_study",
    "simulate",
    "FRAME_COLUMNS",
    "PRESSURE_FLOOR",
]

#: Lower bound [Pa abs] of the pressure used in the air terms of eqs (8) and (13) (they are
#: singular at p = 0). Numerical guard only: a node that reaches it has cavitated, which the
#: model does not describe; ``p_min_bar`` in the metrics shows whether it happened.
PRESSURE_FLOOR = 1000.0

#: time-history columns: (column, source, SI key, display suffix). Source "y" is a state,
#: "aux" an auxiliary output of the right-hand side, "t" time.
FRAME_COLUMNS = (
    ("t_ms", "t", "t", "ms"),
    ("X_ref_mm", "aux", "X_ref", "mm"),
    ("X_mm", "y", "X", "mm"),
    ("v_mps", "y", "v", "mps"),
    ("x_l_mm", "y", "x_l", "mm"),
    ("x_r_mm", "y", "x_r", "mm"),
    ("p_l_bar", "y", "p_l", "bar"),
    ("p_r_bar", "y", "p_r", "bar"),
    ("qv_l_lpm", "aux", "qv_l", "lpm"),
    ("qv_r_lpm", "aux", "qv_r", "lpm"),
    ("q0_l_lpm", "aux", "q0_l", "lpm"),
    ("q0_r_lpm", "aux", "q0_r", "lpm"),
    ("V_amp_l_V", "y", "Va_l", ""),
    ("V_amp_r_V", "y", "Va_r", ""),
    ("V_c_l_V", "aux", "Vc_l", ""),
    ("V_c_r_V", "aux", "Vc_r", ""),
    ("n_l_V", "y", "n_l", ""),
    ("n_r_V", "y", "n_r", ""),
    ("u_V", "aux", "u", ""),
    ("e_um", "aux", "e", "um"),
    ("F_b_l_N", "aux", "F_b_l", "N"),
    ("F_b_r_N", "aux", "F_b_r", "N"),
    ("F_flow_N", "aux", "F_flow", "N"),
    ("Q_main_lpm", "aux", "Q_main", "lpm"),
)

#: Jacobian sparsity and column groups of the model (see model.column_groups)
JACOBIAN_STRUCTURE = M.column_groups()

_STATE_INDEX = {name: i for i, (name, *_rest) in enumerate(M.STATES)}
_AUX_INDEX = {name: i for i, (name, *_rest) in enumerate(M.AUX)}


@dataclass(frozen=True)
class TransientSystem:
    """One design in its study: everything the full model needs (SI).

    A_r0 [m^2] fixed-orifice area; d [m] nozzle diameter; x0 [m] pre-compression; x_max [m]
    upper stop of each piezo-valve (the design's x_max of the simplified model, eq 29).
    """

    main_stage: MainStage
    operating_point: OperatingPoint
    oil: Oil
    pilot: Pilot
    amplifier: Amplifier
    controller: Controller
    solver: Solver
    bender: Bender
    A_r0: float
    d: float
    x0: float
    x_max: float

    def __post_init__(self):
        for name in ("A_r0", "d", "x_max"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0 and math.isfinite(v)):
                raise ValueError(f"TransientSystem.{name} = {v!r} must be a positive number [SI]")
        if not self.x0 >= 0:
            raise ValueError(f"TransientSystem.x0 = {self.x0!r} must be >= 0 m")
        if self.controller.filter_coefficient <= 0:
            raise ValueError("[controller].filter_coefficient must be > 0 1/s")
        if self.pilot.bore_limit and not self.pilot.bore_exponent > 0:
            raise ValueError("[pilot].bore_exponent must be > 0 with bore_limit on")

    def with_(self, **kw) -> TransientSystem:
        """Copy with fields replaced; ``section__field=value`` replaces one field of a section,
        e.g. ``system.with_(controller__anti_windup="clamping", oil__bulk_modulus=1.2e9)``."""
        direct = {k: v for k, v in kw.items() if "__" not in k}
        out = dataclasses.replace(self, **direct) if direct else self
        nested: dict[str, dict] = {}
        for k, v in kw.items():
            if "__" in k:
                sec, name = k.split("__", 1)
                nested.setdefault(sec, {})[name] = v
        for sec, values in nested.items():
            out = dataclasses.replace(out, **{sec: dataclasses.replace(getattr(out, sec), **values)})
        return out

    # ---- derived quantities ------------------------------------------------------------
    @property
    def V0(self) -> float:
        """Pilot chamber volume [m^3], eq (12)."""
        return self.pilot.V0

    @property
    def A_leak_valve(self) -> float:
        """Piezo-valve leakage area at x = 0 [m^2], eq (16): pi*d*r."""
        return math.pi * self.d * self.pilot.r

    def pcr_constant(self) -> float:
        """K [Pa*m^2] of p_cr = K/A (Reynolds rule of the orifices, see model docstring)."""
        oil = self.oil
        return M.pcr_constant(
            oil.density, oil.kinematic_viscosity, oil.discharge_coefficient, self.pilot.critical_reynolds
        )

    def transition_pressure(self, A: float) -> float:
        """Laminar-turbulent transition pressure [Pa] of an orifice of area A [m^2]."""
        if self.pilot.transition_pressure is not None:
            return float(self.pilot.transition_pressure)
        return self.pcr_constant() / A

    def valve_transition_pressure(self, A: float) -> float:
        """Transition pressure [Pa] of a piezo-valve gap of area A [m^2] (``pilot.valve_hydraulic_diameter``)."""
        if self.pilot.transition_pressure is not None:
            return float(self.pilot.transition_pressure)
        if self.pilot.valve_hydraulic_diameter == "annulus":
            return self.pcr_constant() * math.pi * self.d**2 / A**2
        return self.pcr_constant() / A

    def null_pressure(self) -> float:
        """Pilot pressure at null [Pa abs]: fixed orifice (11) in series with the roughness
        leakage (14), (16), with the model's own laminar regularisation (bisection). Computed
        once per system (it is frozen; four callers ask for it in every run), kept outside its
        fields: equality, hashing and the cache keys read the fields only."""
        memo = self.__dict__.get("_null_pressure")
        if memo is not None:
            return memo
        op, oil = self.operating_point, self.oil
        pP, pT, rho, CD = op.supply_pressure, op.tank_pressure, oil.density, oil.discharge_coefficient
        Al = self.A_leak_valve
        p0c = self.transition_pressure(self.A_r0)
        pvc = self.valve_transition_pressure(Al)
        lo, hi = pT, pP
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            g = M.orifice_flow(CD, self.A_r0, pP - mid, p0c, rho) - M.orifice_flow(CD, Al, mid - pT, pvc, rho)
            if g > 0:
                lo = mid
            else:
                hi = mid
        p = 0.5 * (lo + hi)
        object.__setattr__(self, "_null_pressure", p)
        return p

    def null_leakage_analytic(self) -> float:
        """Piezo-valve leakage per valve at null [m^3/s], turbulent orifices in series:
        q = C_D A_r0 A_l,v sqrt(2 (p_P - p_T)/rho0)/sqrt(A_r0^2 + A_l,v^2), eqs (11), (14), (16)."""
        op, oil = self.operating_point, self.oil
        Al = self.A_leak_valve
        return (
            oil.discharge_coefficient
            * self.A_r0
            * Al
            * math.sqrt(2 * (op.supply_pressure - op.tank_pressure) / oil.density)
            / math.sqrt(self.A_r0**2 + Al**2)
        )

    def dead_band_voltage(self) -> float:
        """Bender voltage [V] that cracks a seated valve at null (the pre-compression dead band):
        V_db = (k_rb (x_min + x0) - (p_null - p_T) pi d^2/4)/K_dv, the voltage at which the bender
        force K_dv V of eq (23) and the seat's pressure force of eq (18) overcome the
        pre-compression of eq (17) (x_min = 0: the seat, so k_rb x0). 0 if the pre-compression
        does not hold the valve shut at null (the valve floats: no dead band)."""
        F_p = (self.null_pressure() - self.operating_point.tank_pressure) * math.pi * self.d**2 / 4.0
        b = self.bender
        return max(b.k_rb * (self.pilot.x_min + self.x0) - F_p, 0.0) / b.K_dv

    def compensation_offset(self) -> float:
        """Offset [V] of each amplifier input under dead-band compensation ('+dbc' structures, else
        0): g V_db / K_a, g = ``controller.compensation_gain`` <= 1, so that in steady state each
        amplifier holds its bender at g V_db, short of cracking its seat on the nominal design."""
        c = self.controller
        if not c.compensated:
            return 0.0
        v_db = self.dead_band_voltage() if c.compensation_voltage is None else c.compensation_voltage
        return c.compensation_gain * v_db / self.amplifier.K_a

    def null_seat_margin(self) -> float:
        """Force [N] that still holds each valve on its seat at null with the controller's
        offset in place and no hysteresis: k_rb (x_min + x0) - (p_null - p_T) pi d^2/4 -
        K_dv K_a V_off (eqs 17, 18, 23); negative: the offset alone lifts the valve. The
        hysteresis remnant after motion (about 3 N on a CMBR08) comes off it too, which is why
        q_null is measured after every test."""
        F_p = (self.null_pressure() - self.operating_point.tank_pressure) * math.pi * self.d**2 / 4.0
        held = self.bender.k_rb * (self.pilot.x_min + self.x0) - F_p
        return held - self.bender.K_dv * self.amplifier.K_a * self.compensation_offset()

    def with_frozen_compensation(self) -> TransientSystem:
        """The system with the dead band of its compensation fixed at this design's value
        (``controller.compensation_voltage``), so that a copy with another bender or x0 keeps the
        offset the controller was set up with; itself if it does not compensate or is frozen."""
        c = self.controller
        if not c.compensated or c.compensation_voltage is not None:
            return self
        return self.with_(controller__compensation_voltage=self.dead_band_voltage())

    def state_scales(self) -> dict:
        """Nominal magnitude of each state group [SI]; the absolute tolerance is
        solver.atol times these."""
        ms, amp = self.main_stage, self.amplifier
        return {
            "X_max": ms.max_stroke,
            "v_max": ms.max_velocity,
            "p_P": self.operating_point.supply_pressure,
            "x_max": self.x_max,
            "w_ref": self.x_max * 1e3,  # x_max in 1 ms
            "V_max": amp.V_max,
            "W_ref": amp.V_max * amp.omega_n,
            "n_ref": 0.1 * amp.V_max,
            "I_ref": ms.max_stroke * 1e-2,  # X_max held for 10 ms
            "Q_ref": 1e-8,  # 0.6 L/min for 1 ms
        }

    def scales(self) -> np.ndarray:
        sc = self.state_scales()
        return np.array([sc[key] for _n, _u, key, _d in M.STATES], dtype=float)

    def pack(self) -> np.ndarray:
        """The float64 parameter array of :func:`explorer.physics.transient.model.rhs`."""
        p = np.zeros(M.NP)
        ms, op, oil, pl, amp, c, b = (
            self.main_stage,
            self.operating_point,
            self.oil,
            self.pilot,
            self.amplifier,
            self.controller,
            self.bender,
        )
        p[M.P_PP] = op.supply_pressure
        p[M.P_PT] = op.tank_pressure
        p[M.P_RHO0] = oil.density
        p[M.P_CD] = oil.discharge_coefficient
        p[M.P_E0] = oil.bulk_modulus
        p[M.P_EPS] = oil.air_fraction
        p[M.P_GAMMA] = oil.polytropic_index
        p[M.P_P0] = oil.reference_pressure
        p[M.P_NU] = oil.kinematic_viscosity
        p[M.P_AS] = ms.A_s
        p[M.P_B] = ms.slot_width
        p[M.P_XMS] = ms.max_stroke
        p[M.P_M] = ms.mass
        p[M.P_C] = ms.damping
        p[M.P_CLR] = ms.radial_clearance
        p[M.P_COST] = math.cos(ms.flow_angle)
        p[M.P_VDEAD] = ms.V_dead
        p[M.P_AR0] = self.A_r0
        p[M.P_DN] = self.d
        p[M.P_X0] = self.x0
        p[M.P_XMAXV] = self.x_max
        p[M.P_XMINV] = pl.x_min
        p[M.P_M0] = pl.m0
        p[M.P_CRB] = pl.C_rb
        p[M.P_KRB] = b.k_rb
        p[M.P_KSTOP] = pl.K_stop
        p[M.P_CSTOP] = pl.C_stop
        p[M.P_R] = pl.r
        p[M.P_V0] = pl.V0
        p[M.P_KDV] = b.K_dv
        p[M.P_BWA] = pl.bw_alpha * pl.bw_dv
        p[M.P_BWB] = pl.bw_beta
        p[M.P_BWD] = pl.bw_delta
        p[M.P_HYST] = 1.0 if pl.hysteresis else 0.0
        p[M.P_PCRK] = self.pcr_constant()
        p[M.P_PCR0] = float(pl.transition_pressure) if pl.transition_pressure is not None else 0.0
        p[M.P_JOIN] = 1.0 if pl.area_join == "max" else 0.0
        p[M.P_ANNULUS] = 1.0 if pl.valve_hydraulic_diameter == "annulus" else 0.0
        p[M.P_BORE] = float(pl.bore_exponent) if pl.bore_limit else 0.0
        p[M.P_COMP] = 1.0 if pl.compressibility == "eq13" else 0.0
        p[M.P_SSTOP] = 1.0 if pl.spool_end_stop else 0.0
        p[M.P_KSS] = pl.spool_stop_stiffness
        p[M.P_CSS] = pl.spool_stop_damping
        p[M.P_WN] = amp.omega_n
        p[M.P_XI] = amp.xi
        p[M.P_KA] = amp.K_a
        p[M.P_SLEW] = amp.slew_rate
        p[M.P_VMAX] = amp.V_max
        p[M.P_KP] = c.K_p
        p[M.P_KI] = c.K_I
        p[M.P_KD] = c.K_D
        p[M.P_UMAX] = c.u_max
        p[M.P_NF] = c.filter_coefficient
        p[M.P_AW] = 1.0 if c.anti_windup == "clamping" else 0.0
        p[M.P_SPLIT] = 1.0 if c.split == "output" else 0.0
        p[M.P_ES] = c.split_width_error
        p[M.P_US] = c.split_width_output
        p[M.P_PFLOOR] = PRESSURE_FLOOR
        p[M.P_NODERIV] = 0.0 if c.derivative else 1.0
        p[M.P_CI] = 1.0 if c.conditional_integration else 0.0
        p[M.P_EBAND] = c.integrator_band
        p[M.P_BLEED] = c.integrator_bleed
        p[M.P_VOFF] = self.compensation_offset()
        return p

    def initial_state(self) -> tuple[np.ndarray, str]:
        """Steady null: X = 0 at rest, amplifiers, hysteresis and PID at 0, both valves
        seated and the pilot pressures at the balance of the fixed orifice against the
        roughness leakage. Returns (y0, how): ``how`` is "analytic null" or, if the
        pre-compression cannot hold a valve shut at null, "settled" (50 ms at zero demand)."""
        y = np.zeros(M.NY)
        p = self.null_pressure()
        y[M.IPL] = y[M.IPR] = p
        pl = self.pilot
        F = (p - self.operating_point.tank_pressure) * math.pi * self.d**2 / 4.0
        voff = self.compensation_offset()
        if voff > 0.0:
            # dead-band compensation: the amplifiers already hold the offset, Va = K_a Vc_off, and
            # the hysteresis is where the virgin rise 0 -> Va leaves it: dn/dVa = alpha d_v -
            # (beta + delta) n for a rising Va and n >= 0 (eq 24), n = a/b (1 - exp(-b Va))
            Va = self.amplifier.K_a * voff
            y[M.IVAL] = y[M.IVAR] = Va
            n = 0.0
            if pl.hysteresis and pl.bw_beta + pl.bw_delta > 0.0:
                bb = pl.bw_beta + pl.bw_delta
                n = pl.bw_alpha * pl.bw_dv / bb * -math.expm1(-bb * Va)
            elif pl.hysteresis:
                n = pl.bw_alpha * pl.bw_dv * Va
            y[M.INL] = y[M.INR] = n
            F += self.bender.K_dv * (Va - n)
        k = self.bender.k_rb
        net = F - k * (pl.x_min + self.x0)
        if net <= 0.0:
            x = (F - k * self.x0 + pl.K_stop * pl.x_min) / (k + pl.K_stop)
            y[M.IXL] = y[M.IXR] = x
            return y, "analytic null"
        y[M.IXL] = y[M.IXR] = min(pl.x_min + net / k, self.x_max)
        dem = np.array([M.DEM_STEPS, 1, 0.0, 0.0, 0.0, 0.0])
        s = self.solver
        Y, stats = rodas4(
            y,
            0.0,
            0.05,
            np.zeros(0),
            np.array([0.05]),
            self.pack(),
            dem,
            s.rtol,
            s.atol * self.scales(),
            self.scales(),
            M.N_DYNAMIC,
            *JACOBIAN_STRUCTURE,
            s.max_step,
            s.first_step,
            int(s.max_steps),
        )
        y = Y[-1].copy()
        y[M.IQ0L :] = 0.0
        y[M.IIE] = 0.0
        return y, "settled"

    def parameters(self) -> dict:
        """Every parameter of the run, ``{"section.field": value}`` in SI, with the design
        and the derived quantities the model uses."""
        out = {}
        for name in ("main_stage", "operating_point", "oil", "pilot", "amplifier", "controller", "solver"):
            out.update(as_dict(getattr(self, name), name))
        out.update(
            {
                "design.A_r0": self.A_r0,
                "design.d": self.d,
                "design.x0": self.x0,
                "design.x_max": self.x_max,
                "bender.name": self.bender.name,
                "bender.L_max": self.bender.L_max,
                "bender.F_b_max": self.bender.F_b_max,
                "bender.k_rb": self.bender.k_rb,
                "bender.K_dv": self.bender.K_dv,
                "derived.A_s": self.main_stage.A_s,
                "derived.V_dead": self.main_stage.V_dead,
                "derived.V0": self.V0,
                "derived.slew_rate": self.amplifier.slew_rate,
                "derived.p_cr_fixed_orifice": self.transition_pressure(self.A_r0),
                "derived.p_cr_valve_at_null": self.valve_transition_pressure(self.A_leak_valve),
                "derived.p_null": self.null_pressure(),
                "derived.dead_band_V": self.dead_band_voltage(),
                "derived.compensation_offset_V": self.compensation_offset(),
                "derived.null_seat_margin_N": self.null_seat_margin(),
                "numerics.pressure_floor": PRESSURE_FLOOR,
            }
        )
        return out

    def units(self) -> dict:
        out = {}
        for name in ("main_stage", "operating_point", "oil", "pilot", "amplifier", "controller", "solver"):
            out.update(units_of(getattr(self, name), name))
        out.update(
            {
                "design.A_r0": "m^2",
                "design.d": "m",
                "design.x0": "m",
                "design.x_max": "m",
                "bender.name": "",
                "bender.L_max": "m",
                "bender.F_b_max": "N",
                "bender.k_rb": "N/m",
                "bender.K_dv": "N/V",
                "derived.A_s": "m^2",
                "derived.V_dead": "m^3",
                "derived.V0": "m^3",
                "derived.slew_rate": "V/s",
                "derived.p_cr_fixed_orifice": "Pa",
                "derived.p_cr_valve_at_null": "Pa",
                "derived.p_null": "Pa",
                "derived.dead_band_V": "V",
                "derived.compensation_offset_V": "V",
                "derived.null_seat_margin_N": "N",
                "numerics.pressure_floor": "Pa",
            }
        )
        return out


def system_from_study(study, *, A_r0, d, bender, x0, x_max) -> TransientSystem:
    """The full model of one design of ``study``.

    ``study`` has ``.main_stage``, ``.operating_point``, ``.oil`` and (else defaults)
    ``.pilot``, ``.amplifier``, ``.controller``, ``.solver``. A_r0 [m^2], d [m], x0 [m],
    x_max [m] (the design's x_max, upper stop of each piezo-valve): SI floats or strings with
    units ("0.1 mm^2", "58 um"); ``bender`` an :class:`explorer.physics.params.Bender` or a catalog name.
    """

    def si(value, unit, name):
        return parse_quantity(value, unit, name) if isinstance(value, str) else float(value)

    A_r0, d, x0, x_max = (
        si(A_r0, "m^2", "A_r0"),
        si(d, "m", "d"),
        si(x0, "m", "x0"),
        si(x_max, "m", "x_max"),
    )
    if isinstance(bender, str):
        bender = study.catalog[bender]

    def section(name, cls):
        value = getattr(study, name, None)
        return cls() if value is None else value

    return TransientSystem(
        main_stage=study.main_stage,
        operating_point=study.operating_point,
        oil=study.oil,
        pilot=section("pilot", Pilot),
        amplifier=section("amplifier", Amplifier),
        controller=section("controller", Controller),
        solver=section("solver", Solver),
        bender=bender,
        A_r0=float(A_r0),
        d=float(d),
        x0=float(x0),
        x_max=float(x_max),
    )


@njit(cache=True, nogil=True)  # as rodas4: no GIL held (explorer.core.workers)
def _aux_history(t, Y, prm, dem):
    out = np.empty((t.size, M.NAUX))
    dydt = np.empty(Y.shape[1])
    aux = np.empty(M.NAUX)
    for k in range(t.size):
        M.rhs(t[k], Y[k], prm, dem, dydt, aux)
        for i in range(M.NAUX):
            out[k, i] = aux[i]
    return out


#: the auxiliary outputs the metrics read (:mod:`explorer.physics.transient.metrics`), in the
#: column order of :func:`_metric_aux`
METRIC_AUX = ("X_ref", "qv_l", "qv_r", "Q_main")


@njit(cache=True, nogil=True)
def _metric_aux(t, Y, prm, dem):
    """The ``METRIC_AUX`` columns of :func:`_aux_history`: :func:`~explorer.physics.transient.model.demand`
    and the flow lines of rhs (``piezo_valve_flows``, ``main_stage_flow``), the same numbers
    bit for bit, at about a third of the cost of a whole right-hand side per sample.

    One loop per column, indexing ``Y[k, i]``: the same arithmetic in a third of the time of one
    loop over row views that computes the four columns of a sample together (77-108 against
    280-317 ns per sample, measured on the paper design's tuning step)."""
    out = np.empty((t.size, 4))
    for k in range(t.size):
        out[k, 0] = M.demand(t[k], dem)
    for k in range(t.size):
        out[k, 1], out[k, 2] = M.piezo_valve_flows(Y[k, M.IXL], Y[k, M.IXR], Y[k, M.IPL], Y[k, M.IPR], prm)
    for k in range(t.size):
        out[k, 3] = M.main_stage_flow(Y[k, M.IX], prm)
    return out


@dataclass
class TransientResult:
    """Outcome of :func:`simulate`.

    success, message: solver outcome; metrics: display-unit dict (see
    :mod:`explorer.physics.transient.metrics`); parameters/units: every parameter of the run (SI);
    t [s], Y (states, SI, columns as ``model.STATES``), aux (``model.AUX``); stats: solver
    counters and wall time.
    """

    success: bool
    message: str
    metrics: dict
    parameters: dict
    units: dict
    t: np.ndarray
    Y: np.ndarray
    stats: dict
    test: object = None
    system: TransientSystem | None = field(default=None, repr=False)
    _aux: np.ndarray | None = field(default=None, repr=False)

    @property
    def aux(self) -> np.ndarray:
        """Auxiliary outputs (``model.AUX`` columns) at ``t``: the right-hand side evaluated on
        the history, computed on first use (the metrics need only ``METRIC_AUX``); NaN for
        a failed run."""
        if self._aux is None:
            if self.success:
                self._aux = _aux_history(self.t, self.Y, self.system.pack(), self.test.pack())
                check_interrupt()  # as after the run's own compiled calls
            else:
                self._aux = np.full((self.t.size, M.NAUX), np.nan)
        return self._aux

    def history(self) -> dict:
        """Time history as SI arrays keyed by state and auxiliary names (plus ``t``)."""
        out = {"t": self.t}
        for name, i in _STATE_INDEX.items():
            out[name] = self.Y[:, i]
        for name, i in _AUX_INDEX.items():
            out[name] = self.aux[:, i]
        return out

    def to_frame(self):
        """pandas DataFrame of the time history, display units in the column names
        (``FRAME_COLUMNS``)."""
        import pandas as pd  # deferred: a hand-off to the user; the physics never uses pandas (pyproject ignore)

        h = self.history()
        return pd.DataFrame({col: h[key] * DISPLAY_FACTOR[unit] for col, _src, key, unit in FRAME_COLUMNS})


def _output_grid(test, dt):
    if isinstance(test, SineTest):
        # whole periods on a grid that holds every cycle boundary, then the null hold
        per = test.period
        dt_s = per / math.ceil(per / dt - 1e-9)
        n = max(int(round(test.sine_end / dt_s)), 1)
        grid = np.linspace(0.0, test.sine_end, n + 1)
        if test.null_time > 0:
            m = max(int(math.ceil(test.null_time / dt - 1e-9)), 1)
            grid = np.r_[grid, np.linspace(test.sine_end, test.duration, m + 1)[1:]]
        return grid
    n = max(int(round(test.duration / dt)), 1)
    return np.linspace(0.0, test.duration, n + 1)


def simulate(system: TransientSystem, test, *, solver: Solver | None = None) -> TransientResult:
    """Run ``test`` (StepTest, SineTest, DemandTest or a callable X_ref(t) [m] with a
    ``duration`` [s]) on ``system`` from the steady null.

    ``solver`` overrides ``system.solver``. Never raises for a numerical failure: a run
    that fails returns ``success=False`` with the solver's message and whatever metrics
    the reached part allows (none if it stopped early).
    """
    test = as_test(test)
    if solver is not None:
        system = dataclasses.replace(system, solver=solver)
    s = system.solver
    params = system.parameters()
    units = system.units()
    params["test"] = {f.name: getattr(test, f.name) for f in fields(test) if f.name != "demand"}
    params["test.kind"] = test.kind
    t_out = _output_grid(test, s.output_step)
    prm = system.pack()
    dem = test.pack()
    breaks = np.asarray(test.breaks, dtype=float)
    scales = system.scales()
    t0 = time.perf_counter()
    try:
        y0, how = system.initial_state()
        params["initial_condition"] = how
        if s.method == "rodas4":
            Y, st = rodas4(
                y0,
                0.0,
                test.duration,
                breaks,
                t_out,
                prm,
                dem,
                s.rtol,
                s.atol * scales,
                scales,
                M.N_DYNAMIC,
                *JACOBIAN_STRUCTURE,
                s.max_step,
                s.first_step,
                int(s.max_steps),
            )
            status = int(st[0])
            message = STATUS_MESSAGES[status]
            if status != 0:
                message += f" (stopped at t = {st[5] * 1e3:.4g} ms)"
        else:
            Y, st, message = solve_scipy(
                s.method, y0, 0.0, test.duration, breaks, t_out, prm, dem, s.rtol, s.atol * scales, s.max_step
            )
            status = int(st[0])
    except NUMERICAL_FAILURES as exc:
        # a run these numbers defeat (overflow, a singular Newton matrix, a non-finite step) is
        # data: the batch marks its row and goes on; any other exception is a bug and propagates
        Y = np.full((t_out.size, M.NY), np.nan)
        st = np.array([1, 0, 0, 0, 0, 0.0])
        status = 1
        message = f"{type(exc).__name__}: {exc}"
    wall = time.perf_counter() - t0
    success = status == 0 and bool(np.isfinite(Y).all())
    if status == 0 and not success:
        message = "The solution became non-finite."
    check_interrupt()  # a Ctrl-C during the compiled calls is lost in numba's boxing (explorer.core.interrupt)
    stats = {
        "n_steps": int(st[1]),
        "n_rejected": int(st[2]),
        "n_rhs": int(st[3]),
        "n_jacobian": int(st[4]),
        "wall_s": wall,
        "method": s.method,
    }
    result = TransientResult(success, message, {}, params, units, t_out, Y, stats, test, system)
    if success:  # Y finite
        h = {"t": t_out}
        for name, i in _STATE_INDEX.items():
            h[name] = Y[:, i]
        for name, col in zip(METRIC_AUX, _metric_aux(t_out, Y, prm, dem).T):
            h[name] = col
        metrics = common_metrics(t_out, h)
        if isinstance(test, StepTest):
            metrics.update(step_metrics(t_out, h, test))
        elif isinstance(test, SineTest):
            metrics.update(sine_metrics(t_out, h, test))
        result.metrics = metrics
    return result


class _CallableModule(types.ModuleType):
    """``explorer.physics.transient.system(system, test)`` calls :func:`simulate` even where the name
    is bound to this module: the submodule and the function share the name, and importing the
    submodule (``from explorer.physics.transient.system import FRAME_COLUMNS``) rebinds
    ``explorer.physics.transient.system`` to it (as :mod:`explorer.analysis.optimise` does)."""

    def __call__(self, *args, **kw):
        return simulate(*args, **kw)


sys.modules[__name__].__class__ = _CallableModule
