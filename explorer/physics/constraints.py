"""One design, or a broadcast array of designs, through the simplified model and the
constraints (31)–(34) of [1].

Each constraint is a named margin normalised so that ``g <= 0`` is feasible:

==================  =================================================  ========
name                g                                                  eq
==================  =================================================  ========
``operating_point`` (p_T − p_r)/(p_P − p_T): a real operating point    (27)–(29)
``stroke``          (x_max + x0)/L_max − 1                             (31)
``force``           F_flow0/(F_b,max + k_rb·x0) − 1                    (32)
``meter``           4·x_max/d − 1  (the gap, not the nozzle, meters)   (33)
``fail_safe``       1 − x0/x0_fail-safe  (optional)                    (34)
==================  =================================================  ========

beside the physical margins a designer reads: stroke margin L_max − x_max − x0 [m], force
margin F_b,max + k_rb·x0 − F_flow0 [N] and meter ratio (π d²/4)/(π d x_max) = d/(4 x_max).

References
----------
.. [1] P. Tamburrano et al., Energies 13(9) 2267, 2020. doi:10.3390/en13092267
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from explorer.physics import simplified as sm
from explorer.physics.params import MainStage, Oil, OperatingPoint, quantity

__all__ = [
    "Stage",
    "Constraints",
    "CONSTRAINTS",
    "evaluate_arrays",
    "violated_names",
    "bits_to_names",
    "PINNED_X0_RULES",
    "X0_RULES",
    "x0_of_rule",
    "x0_lower_bound",
    "x0_seat_force",
    "x0_free",
    "X0_SEAT_MARGIN",
    "DEFAULT_X0_POINTS",
]

#: the x0 rules that set x0 from (d, bender): eq (34)'s fail-safe value, eq (32)'s minimum
PINNED_X0_RULES = ("fail-safe", "minimum")
#: every x0 rule of a study: "free" makes x0 a design variable between :func:`x0_lower_bound`
#: and the stroke limit L_max - x_max (the sweep's x0 axis, explorer.analysis.survey.grid_sweep)
X0_RULES = ("free", *PINNED_X0_RULES)

#: the relative margin up to which the free x0 rule raises x0 for the seat (see
#: :func:`x0_seat_force`): 3 standard deviations of the bender's catalog spread (±20 % as ±2 sd,
#: explorer.analysis.robust.tolerances reference [3]), so that 99.9 % of the benders keep the valve
#: seated at null after motion, where a nominal design seated with less margin floats in a part of them
X0_SEAT_MARGIN = 0.3
#: x0 values of the free x0 axis per (A_r0, d, bender), lower bound to stroke limit
DEFAULT_X0_POINTS = 32

#: constraint names in bit order (bit i set = constraint i violated)
CONSTRAINTS = ("operating_point", "stroke", "force", "meter", "fail_safe")
#: what each constraint says, for sentences (diagnosis, recommendation); legends use shorter forms
CONSTRAINT_MEANING = {
    "operating_point": "the operating point, p_r > p_T (eqs 27-29)",
    "stroke": "the bender stroke, x_max + x0 <= L_max (eq 31)",
    "force": "the blocking force, F_flow0 <= F_b,max + k_rb x0 (eq 32)",
    "meter": "gap metering, x_max < d/4 (eq 33)",
    "fail_safe": "the fail-safe closure, k_rb x0 >= 1.2 F_flow0 (eq 34)",
}
BIT = {name: 1 << i for i, name in enumerate(CONSTRAINTS)}


@dataclass(frozen=True)
class Constraints:
    """Which inequalities apply (study section ``[constraints]``)."""

    fail_safe: bool | None = field(
        default=None,
        metadata={
            "doc": "require x0 >= the fail-safe value of eq (34); default: true when the x0 rule is "
            '"fail-safe" or "free" (then the lower bound of x0), false for "minimum" or a range'
        },
    )
    fail_safe_factor: float = quantity(1.2, "", "1.2", "safety factor of eq (34) (allows for hysteresis)")


#: Bouc-Wen coefficients of the full model's defaults (explorer.physics.transient.model_params.Pilot: alpha*d_v
#: = 0.24, beta = delta = 0.012 1/V; a test holds them equal) and the largest drive swing the
#: tests can make: 0 -> 100 V -> 0, the amplifier's V_max, which the saturated PID output
#: (u_max K_a = 5 V x 20) commands; three drives as the cyclic step tests' default repeats.
BOUC_WEN_DEFAULTS = {"alpha_dv": 0.24, "beta": 0.012, "delta": 0.012, "V_swing": 100.0, "cycles": 3}

#: Default hysteresis remnant |n| [V] at null after motion, eq (24) integrated over
#: BOUC_WEN_DEFAULTS (7.99 V; 7.75 V after a single drive): the largest the tests can leave,
#: so the simplified null leakage is the worst after motion (the paper's design measures
#: 5.4 V after its 1 mm step, whose drive peaks at 76 V). A declared parameter of Stage.
REMNANT_VOLTAGE = float(abs(sm.bouc_wen_remnant_eq24(**BOUC_WEN_DEFAULTS)))


@lru_cache(maxsize=256)
def remnant_voltage(alpha_dv: float, beta: float, delta: float, V_swing: float, cycles: int) -> float:
    """|n| [V] of eq (24) after ``cycles`` drives 0 -> V_swing -> 0 (cached: a study's stage asks
    for it with the same coefficients many times)."""
    return float(abs(sm.bouc_wen_remnant_eq24(alpha_dv, beta, delta, V_swing, cycles)))


@dataclass(frozen=True)
class Stage:
    """The scalar inputs of the simplified model: main stage, operating point, oil, seat roughness.

    Derived quantities that do not depend on the pilot design are properties.
    """

    main_stage: MainStage = MainStage()
    operating_point: OperatingPoint = OperatingPoint()
    oil: Oil = Oil()
    roughness: float = 1e-6  # seat roughness r of eq (16) [m]
    fail_safe_factor: float = 1.2
    #: hysteresis remnant |n| [V] of eq (24) at null after motion; remnant force K_dv·|n| (eq 23)
    #: pushes the valve open (REMNANT_VOLTAGE: the default and its source); 0: no remnant
    remnant_voltage: float = REMNANT_VOLTAGE
    #: V_max of the benders [V]: K_dv = F_b,max / V_max, eq (23) (Table 4: 100 V for the CMBR series)
    drive_voltage: float = 100.0
    #: p of the smooth minimum of curtain and bore area, as the full model's pilot.bore_exponent;
    #: <= 0: no bore limit
    bore_exponent: float = 16.0

    def F_remnant(self, F_b_max):
        """Hysteresis remnant force at null [N], eqs (23)-(24): K_dv·|n| = F_b,max/V_max·|n|."""
        return np.asarray(F_b_max, dtype=float) / self.drive_voltage * abs(self.remnant_voltage)

    def null_state(self, A_r0, d, k_rb, x0, F_b_max, x_max):
        """Opening x_null [m] and leakage q_null [m^3/s] per valve at null, seated or floating:
        :meth:`null_balance` with the remnant force."""
        return self.null_balance(A_r0, d, k_rb, x0, self.F_remnant(F_b_max), x_max)

    def null_balance(self, A_r0, d, k_rb, x0, F_b, x_max):
        """Opening x_null [m] and leakage q_null [m^3/s] per valve at null under a bender force
        F_b [N] (> 0 pushes the valve open, < 0 holds it down; broadcasts):
        :func:`explorer.physics.simplified.null_float_eq11_14_18` at this stage."""
        op, oil = self.operating_point, self.oil
        return sm.null_float_eq11_14_18(
            A_r0,
            d,
            self.roughness,
            k_rb,
            x0,
            F_b,
            x_max,
            op.supply_pressure,
            op.tank_pressure,
            oil.density,
            oil.discharge_coefficient,
            self.bore_exponent,
        )

    @property
    def delta_F(self) -> float:
        """Flow force plus damping at the design point, eq (27) [N]."""
        ms, op, oil = self.main_stage, self.operating_point, self.oil
        return float(
            sm.spool_load_eq27(
                oil.discharge_coefficient,
                ms.slot_width,
                ms.max_stroke,
                op.supply_pressure,
                op.tank_pressure,
                ms.flow_angle,
                ms.damping,
                ms.max_velocity,
            )
        )

    @property
    def Q_max(self) -> float:
        """Main flow at X_max, eq (5) [m^3/s]."""
        ms, op, oil = self.main_stage, self.operating_point, self.oil
        return float(
            sm.Q_max_eq5(
                oil.discharge_coefficient,
                ms.slot_width,
                ms.max_stroke,
                op.supply_pressure,
                op.tank_pressure,
                oil.density,
            )
        )

    @property
    def A_r0_min(self) -> float:
        """A_r0 below which there is no real operating point (p_r <= p_T) [m^2]; NaN when no A_r0
        gives one (the main stage needs more than p_P - p_T: no warning, callers test for it)."""
        ms, op, oil = self.main_stage, self.operating_point, self.oil
        with np.errstate(invalid="ignore"):
            return float(
                sm.A_r0_no_operating_point(
                    self.delta_F,
                    ms.max_velocity,
                    ms.A_s,
                    op.supply_pressure,
                    op.tank_pressure,
                    oil.density,
                    oil.discharge_coefficient,
                )
            )

    def ar0_quantities(self, A_r0):
        """p_l, p_r [Pa], qvr_max [m^3/s], h = x_max·d [m^2] and the operating flag, per A_r0."""
        ms, op, oil = self.main_stage, self.operating_point, self.oil
        A_r0 = np.asarray(A_r0, dtype=float)
        C_D, rho = oil.discharge_coefficient, oil.density
        p_l = sm.p_l_eq28(A_r0, ms.max_velocity, ms.A_s, op.supply_pressure, rho, C_D)
        p_r = sm.p_r_eq27(p_l, self.delta_F, ms.A_s)
        operating = p_r > op.tank_pressure
        # where p_r < p_T eq (30) still evaluates (p_P - p_r > 0); h is inf there
        qvr = sm.qvr_max_eq30(A_r0, p_r, ms.max_velocity, ms.A_s, op.supply_pressure, rho, C_D)
        h = sm.gap_coefficient(qvr, p_r, op.tank_pressure, rho, C_D)
        return p_l, p_r, qvr, h, operating

    def F_flow0(self, d):
        op = self.operating_point
        return sm.F_flow0_eq18(np.asarray(d, dtype=float), op.supply_pressure, op.tank_pressure)

    def x0_failsafe(self, d, k_rb):
        op = self.operating_point
        return sm.x0_failsafe_eq34(
            np.asarray(d, dtype=float), k_rb, op.supply_pressure, op.tank_pressure, self.fail_safe_factor
        )

    def x0_minimum(self, d, F_b_max, k_rb):
        op = self.operating_point
        return sm.x0_minimum_eq32(
            np.asarray(d, dtype=float), F_b_max, k_rb, op.supply_pressure, op.tank_pressure
        )

    def q_null(self, A_r0, d):
        op, oil = self.operating_point, self.oil
        return sm.q_null_eq11_14_16(
            A_r0,
            d,
            self.roughness,
            op.supply_pressure,
            op.tank_pressure,
            oil.density,
            oil.discharge_coefficient,
        )


def x0_lower_bound(stage: Stage, d, F_b_max, k_rb, *, fail_safe: bool):
    """The smallest admissible x0 [m]: the fail-safe value of eq (34) when the fail-safe
    constraint is on, else the smallest x0 >= 0 meeting the blocking force (32)."""
    if fail_safe:
        return stage.x0_failsafe(d, k_rb)
    return stage.x0_minimum(d, F_b_max, k_rb)


def x0_of_rule(stage: Stage, rule: str, d, F_b_max, k_rb, *, fail_safe: bool):
    """x0 [m] of a rule at (d, bender), broadcast: "fail-safe" eq (34), "minimum" eq (32), "free"
    the lower bound of the free x0 (:func:`x0_lower_bound`; the free choice itself depends on
    A_r0 too and is the sweep's, explorer.analysis.survey.grid_sweep.choose_x0). The one home of
    the x0 rules: every module that turns a rule into a value calls this."""
    if rule == "fail-safe":
        return stage.x0_failsafe(d, k_rb)
    if rule == "minimum":
        return stage.x0_minimum(d, F_b_max, k_rb)
    if rule == "free":
        return x0_lower_bound(stage, d, F_b_max, k_rb, fail_safe=fail_safe)
    raise ValueError(f"unknown x0 rule {rule!r}; choose one of {', '.join(X0_RULES)}")


def x0_seat_force(stage: Stage, d, F_b_max):
    """The force [N] the spring k_rb·x0 must exceed for the valve to stay seated at null after
    motion: the pressure force on the seated nozzle, eq (18)'s F_flow0 = (p_P − p_T)·π d²/4 (the
    seated null pressure of eqs 11, 14, 16 is p_P to within (π d r / A_r0)², below 0.1 %), plus
    the hysteresis remnant force K_dv·|n| of eqs (23)-(24) (:meth:`Stage.null_state`)."""
    return stage.F_flow0(d) + stage.F_remnant(F_b_max)


def x0_free(
    stage: Stage,
    A_r0,
    d,
    L_max,
    F_b_max,
    k_rb,
    *,
    fail_safe: bool,
    n: int = DEFAULT_X0_POINTS,
    seat_margin: float = X0_SEAT_MARGIN,
):
    """The free x0 rule [m] for broadcast designs: on the axis x0_k = x0_lo + t_k·max(L_max −
    x_max − x0_lo, 0), t_k = k/(n − 1), x0_lo = :func:`x0_lower_bound`, the feasible point
    ((27)-(34) all met) that maximises

        min(s, c, ρ),  s = (L_max − x_max − x0)/L_max,  c = 1 − F_seat/(k_rb·x0),  ρ = seat_margin

    (F_seat :func:`x0_seat_force`), the first such point (the smallest x0) on a tie. s is how far
    the bender's stroke may fall short (relative) before (31) fails, c how far its stiffness may
    before the valve floats off its seat at null after motion: more x0 cures the null leakage at
    the cost of stroke margin; the rule centres x0 between the two and stops raising it once the
    seat has the margin ρ. Where no feasible point has min(s, c) > 0 (the valve floats at every x0
    short of the stroke limit), the first feasible point: the most stroke margin, the objective. The sweep's kernel (explorer.analysis.survey.grid_sweep) computes the
    same choice for a whole grid.

    Returns (x0 [m], feasible): where no point of the axis is feasible, x0 is x0_lo and
    ``feasible`` False.
    """
    A_r0, d, L, F, K = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (A_r0, d, L_max, F_b_max, k_rb))
    )
    _, _, _, h, operating = stage.ar0_quantities(A_r0)
    lo = np.asarray(x0_lower_bound(stage, d, F, K, fail_safe=fail_safe), dtype=float)
    t = np.linspace(0.0, 1.0, int(n))
    with np.errstate(invalid="ignore", divide="ignore"):
        xm = np.where(operating, h / d, np.inf)
        span = np.maximum(np.where(operating, L - xm - lo, 0.0), 0.0)
        X = lo[..., None] + t * span[..., None]
        xm_, L_, F_, K_ = (v[..., None] for v in (xm, L, F, K))
        F0 = stage.F_flow0(d)[..., None]
        ok = operating[..., None] & (xm_ + X <= L_) & (F0 <= F_ + K_ * X) & (4.0 * xm_ < d[..., None])
        if fail_safe:
            ok &= X >= stage.x0_failsafe(d, K)[..., None]
        c = 1.0 - x0_seat_force(stage, d, F)[..., None] / (K_ * X)
        score = np.minimum(np.minimum((L_ - xm_ - X) / L_, c), seat_margin)
    score = np.where(ok, score, -np.inf)
    k = np.argmax(score, axis=-1)
    feasible = ok.any(axis=-1)
    # no x0 with both margins positive: the objective decides, the first feasible x0 (the most stroke)
    best = np.take_along_axis(score, k[..., None], axis=-1)[..., 0]
    k = np.where(best <= 0.0, np.argmax(ok, axis=-1), k)
    x0 = np.take_along_axis(X, k[..., None], axis=-1)[..., 0]
    return np.where(feasible, x0, lo), feasible


def evaluate_arrays(stage: Stage, A_r0, d, L_max, F_b_max, k_rb, x0, *, fail_safe=False) -> dict:
    """Every output of the simplified model and every margin, for broadcast inputs (SI).

    Parameters
    ----------
    stage : Stage
    A_r0 : fixed-orifice area [m^2]
    d : nozzle diameter [m]
    L_max, F_b_max, k_rb : bender free stroke [m], blocking force [N], stiffness [N/m]
    x0 : pre-compression [m]
    fail_safe : bool
        Whether the fail-safe condition (34) is a constraint.

    Returns
    -------
    dict of numpy arrays, all of the broadcast shape: ``p_l, p_r`` [Pa], ``qvr_max`` [m^3/s],
    ``x_max`` [m] (NaN where there is no operating point), ``F_flow0`` [N], ``x0``,
    ``x0_failsafe`` [m], ``q_null`` [m^3/s] (leakage per valve at null after motion: the valve
    floats off its seat where k_rb·x0 is below the pressure force on the seat plus the
    hysteresis remnant force, :meth:`Stage.null_state`), ``x_null`` [m] (its opening there, 0
    when seated), ``q_null_seated`` [m^3/s] (the leakage if it were seated, eqs 11, 14, 16),
    ``F_remnant`` [N] (K_dv·|n|), ``stroke_margin`` [m], ``force_margin`` [N],
    ``meter_ratio`` [-], ``g_<name>`` for each constraint, ``violated_bits`` (uint8) and
    ``feasible`` (bool).
    """
    A_r0, d, L_max, F_b_max, k_rb, x0 = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (A_r0, d, L_max, F_b_max, k_rb, x0))
    )
    op = stage.operating_point
    p_l, p_r, qvr, h, operating = stage.ar0_quantities(A_r0)
    with np.errstate(invalid="ignore", divide="ignore"):
        x_max = np.where(operating, h / d, np.nan)
        F0 = stage.F_flow0(d)
        x0_fs = stage.x0_failsafe(d, k_rb)
        out = {
            "p_l": p_l,
            "p_r": p_r,
            "qvr_max": qvr,
            "x_max": x_max,
            "F_flow0": F0,
            "x0": x0,
            "x0_failsafe": x0_fs,
            "q_null_seated": stage.q_null(A_r0, d),
            "stroke_margin": L_max - x_max - x0,
            "force_margin": F_b_max + k_rb * x0 - F0,
            "meter_ratio": d / (4.0 * x_max),
            "g_operating_point": (op.tank_pressure - p_r) / (op.supply_pressure - op.tank_pressure),
            "g_stroke": (x_max + x0) / L_max - 1.0,
            "g_force": F0 / (F_b_max + k_rb * x0) - 1.0,
            "g_meter": 4.0 * x_max / d - 1.0,
            "g_fail_safe": 1.0 - x0 / x0_fs,
        }
    out["F_remnant"] = np.broadcast_to(stage.F_remnant(F_b_max), A_r0.shape)
    out["x_null"], out["q_null"] = stage.null_state(A_r0, d, k_rb, x0, F_b_max, x_max)
    bits = np.where(operating, 0, BIT["operating_point"]).astype(np.uint8)
    ok = operating
    bits |= np.where(ok & (out["g_stroke"] > 0), BIT["stroke"], 0).astype(np.uint8)
    bits |= np.where(out["g_force"] > 0, BIT["force"], 0).astype(np.uint8)
    bits |= np.where(ok & (out["g_meter"] >= 0), BIT["meter"], 0).astype(np.uint8)
    if fail_safe:
        bits |= np.where(x0 < x0_fs, BIT["fail_safe"], 0).astype(np.uint8)
    out["violated_bits"] = bits
    out["feasible"] = bits == 0
    return out


def bits_to_names(bits: int) -> list[str]:
    """Names of the constraints set in a violation bit mask."""
    return [name for name in CONSTRAINTS if int(bits) & BIT[name]]


def violated_names(bits) -> np.ndarray:
    """Array of ``"stroke;meter"``-style strings, one per element of ``bits`` ("" when feasible)."""
    bits = np.asarray(bits)
    table = np.array([";".join(bits_to_names(b)) for b in range(1 << len(CONSTRAINTS))], dtype=object)
    return table[bits.astype(np.intp)]
