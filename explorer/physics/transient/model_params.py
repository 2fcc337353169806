"""Parameters of the full transient model (Section 3 of [1]): study sections
``[pilot]``, ``[amplifier]``, ``[controller]`` and ``[solver]``.

Every numeric field is SI and is built with :func:`explorer.physics.params.quantity`, so its
``metadata`` carries the unit, the paper's symbol and a ``doc`` with the source of the
default. Non-numeric options carry ``metadata={"choices": (...), "doc": ...}``.

What the paper prints is taken from its Table 4 and Section 3. What it leaves open
(Bouc-Wen coefficients, the laminar region of the orifice laws, the join of the orifice
area at zero opening, the derivative filter, anti-windup, the smoothing of the valve
split, the spool end stop) has a default whose reason is given in ``doc``.

References
----------
.. [1] P. Tamburrano et al., Energies 13(9) 2267, 2020. doi:10.3390/en13092267
.. [2] PI (Physik Instrumente), "Piezo tutorial: displacement, hysteresis, creep",
   http://www.piceramic.com/piezo_tutorial5.php: the open-loop hysteresis gap of a piezo
   actuator "widens to a maximum of 10 % to 15 % under large-signal conditions".
.. [3] MathWorks, Simscape Fluids (SimHydraulics) "Fixed Orifice" / "Variable Orifice"
   blocks: laminar-turbulent transition at a critical Reynolds number, default 12,
   q = C_D A sqrt(2/rho) p / (p^2 + p_cr^2)^(1/4).
.. [4] MathWorks, Simulink "PID Controller" block: filter coefficient N default 100,
   anti-windup method default "none", filter coefficient default 100.
.. [5] K. J. Astrom, T. Hagglund, "Advanced PID Control", ISA 2006, Sect. 3.4: the
   derivative filter time constant T_d/N with N = 2...20.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from explorer.physics.params import quantity

__all__ = ["Pilot", "Amplifier", "Controller", "Solver", "as_dict", "units_of", "STRUCTURES"]

#: controller structures of ``[controller].structure``: the base law (pid, pi) and the options
#: conditional integration (ci) and dead-band compensation (dbc), alone or together
STRUCTURES = ("pid", "pi", "pid+ci", "pi+ci", "pid+dbc", "pi+dbc", "pid+ci+dbc", "pi+ci+dbc")


def _choice(default, choices, doc):
    return field(default=default, metadata={"choices": tuple(choices), "doc": doc})


def _flag(default, doc):
    return field(default=bool(default), metadata={"doc": doc})


@dataclass(frozen=True)
class Pilot:
    """Pilot stage: ring-bender and closure member, pilot chamber, orifice and hysteresis
    options (eqs 9-20, 23-24 of [1])."""

    m0: float = quantity(
        0.020, "kg", "m_0", "moving mass of ring bender and closure member, eq (17) (Table 4)"
    )
    C_rb: float = quantity(26.0, "N*s/m", "C_rb", "viscous damping of the ring bender, eq (17) (Table 4)")
    K_stop: float = quantity(
        1e8, "N/m", "K_stop", "contact stiffness of both bender stops, eqs (19)-(20) (Table 4)"
    )
    C_stop: float = quantity(
        500.0, "N*s/m", "C_stop", "contact damping of both bender stops, eqs (19)-(20) (Table 4)"
    )
    x_min: float = quantity(
        0.0, "m", "x_min", "lower stop of the closure member: the nozzle seat, eq (20) (Table 4)"
    )
    r: float = quantity(
        1e-6,
        "m",
        "r",
        "surface roughness of nozzle tip and closure member; leakage area pi*d*r at x = 0, eq (16) (Table 4)",
    )
    D0: float = quantity(3e-3, "m", "D_0", "pilot chamber diameter, V0 = pi*D0^2/4*L0, eq (12) (Table 4)")
    L0: float = quantity(40e-3, "m", "L_0", "pilot chamber length, eq (12) (Table 4)")
    bw_alpha: float = quantity(
        1.0,
        "",
        "alpha",
        "Bouc-Wen coefficient, eq (24); only the product alpha*d_v enters. Not printed in [1] (taken "
        "there from Persson et al. 2015 / Tamburrano et al. 2018); 1 so that d_v carries the product",
    )
    bw_dv: float = quantity(
        0.24,
        "",
        "d_v",
        "Bouc-Wen coefficient, eq (24), n in volts so alpha*d_v is dimensionless. Not printed in [1]. "
        "alpha*d_v = 0.24 with beta = delta = 0.012 1/V: a 0 -> 100 V -> 0 drive from the virgin state "
        "n = 0 (as every run starts) opens a gap of 10.5 V between the rising and falling branch of "
        "V_amp - n, 10.5 % of the span: the lower end of the 10-15 % large-signal gap of piezo "
        "actuators [2]. Lower end because the remnant after the return to 0 V (n = -7.8 V first "
        "stroke, -8.0 V repeated: 3.0-3.1 N on a CMBR08) must fit in the 20 % margin that the paper's "
        "fail-safe pre-compression (eq 34, factor 1.2) keeps 'for hysteresis' (3.3 N at null for the "
        "paper's design); a 12.5 % gap (0.29, 0.01, 0.01) leaves -9.8 V and lifts the valve at null. "
        "beta = delta: the symmetric choice, no evidence for another shape",
    )
    bw_beta: float = quantity(0.012, "1/V", "beta", "Bouc-Wen coefficient, eq (24); see d_v")
    bw_delta: float = quantity(0.012, "1/V", "delta", "Bouc-Wen coefficient, eq (24); see d_v")
    hysteresis: bool = _flag(True, "Bouc-Wen hysteresis on (eq 24); off gives F_b = K_dv*V_amp")
    critical_reynolds: float = quantity(
        12.0,
        "",
        "Re_cr",
        "laminar region of every orifice law (11), (14), (16): q = C_D A sqrt(2/rho0) dp/(dp^2 + p_cr^2)^(1/4) "
        "with p_cr = rho0/2 (Re_cr nu/(C_D D_H))^2, D_H = sqrt(4A/pi). Not in [1]; 12 is the default of "
        "Simscape's orifice blocks [3], the tool the paper used",
    )
    transition_pressure: float | None = quantity(
        None,
        "Pa",
        "p_cr",
        "if given, one fixed transition pressure for every orifice instead of the Reynolds rule",
    )
    area_join: str = _choice(
        "sum",
        ("sum", "max"),
        "join of opening and leakage area, eqs (3)/(4) and (15)/(16): 'sum' A = pi d (r + max(x, 0)) and "
        "A = b (|X| + c) (smooth in x, the roughness gap stays in series with the opening), 'max' A = "
        "pi d max(x, r) and b max(|X|, c) (the paper's words read literally)",
    )
    bore_limit: bool = _flag(
        True,
        "the nozzle bore limits the piezo-valve area: A = smooth min(curtain pi d (x + r), bore pi d^2/4), "
        "so an opening beyond d/4 (the meter limit of eq 33) adds no area. Not in [1], whose eq (15) grows "
        "without bound; off: A = pi d (x + r)",
    )
    bore_exponent: float = quantity(
        16.0,
        "",
        "p_bore",
        "exponent of the p-norm smooth minimum A = A_c (1 + (A_c/A_n)^p)^(-1/p) of curtain and bore area: "
        "at most 2^(-1/p) = 4.2 % below the hard minimum (where they are equal), 3e-12 below it at the paper's "
        "x_max (A_c/A_n = 0.22). 16 keeps the join within a few % of the opening d/4 while its slope stays "
        "bounded by 1 (smooth for the integrator)",
    )
    valve_hydraulic_diameter: str = _choice(
        "round",
        ("round", "annulus"),
        "hydraulic diameter of the piezo-valve gap in the Reynolds rule of the laminar region: "
        "'round' D_H = sqrt(4A/pi), Simscape's convention for its orifice blocks, which keeps the "
        "seat leakage on the turbulent law of eq (16) as printed (the laminar region is then a "
        "regularisation only); 'annulus' D_H = 2(x + r), the gap's own: at null p_cr is then about "
        "138 bar, the leakage flow transitional (Re ~ 15), and the null leakage 8.6 % lower",
    )
    compressibility: str = _choice(
        "mass",
        ("mass", "eq13"),
        "pressure law of every chamber: 'mass' d(rho V)/dt = rho0 sum(q) with rho(p) of eq (8) (eqs 6 "
        "and 12 with E = rho0/(d rho/d p); exactly mass-conservative), 'eq13' dp/dt = E(p)/V (sum q - dV/dt) "
        "with E(p) of eq (13); they differ by about 1 % in E",
    )
    spool_end_stop: bool = _flag(
        True,
        "hard stop of the main spool at +-X_max, where the spool-end volume V_dead - A_s X vanishes "
        "(implied by eq 7, not printed in [1])",
    )
    spool_stop_stiffness: float = quantity(
        1e8, "N/m", "K_stop,s", "contact stiffness of the spool end stop; not in [1], the bender stop's value"
    )
    spool_stop_damping: float = quantity(
        500.0,
        "N*s/m",
        "C_stop,s",
        "contact damping of the spool end stop; not in [1], the bender stop's value",
    )

    @property
    def V0(self) -> float:
        """Pilot chamber volume [m^3], eq (12): V0 = pi*D0^2/4*L0."""
        return math.pi * self.D0**2 / 4.0 * self.L0


@dataclass(frozen=True)
class Amplifier:
    """Piezo amplifier, eqs (21)-(22) of [1] (Table 4), one per valve."""

    omega_n: float = quantity(
        1400.0, "rad/s", "omega_n", "natural frequency of the amplifier, eq (21) (Table 4)"
    )
    xi: float = quantity(1.5, "", "xi", "damping ratio of the amplifier, eq (21) (Table 4)")
    K_a: float = quantity(20.0, "", "K_a", "voltage gain of the amplifier, eq (21) (Table 4)")
    I_max: float = quantity(
        1.0, "A", "I_max", "largest output current; slew limit I_max/Cap, eq (22) (Table 4)"
    )
    capacitance: float = quantity(
        2 * 1740e-9, "F", "Cap", "capacitance of the ring bender, 2 x 1740 nF, eq (22) (Table 4)"
    )
    V_max: float = quantity(100.0, "V", "V_max", "largest output voltage, +-V_max (Table 4)")

    @property
    def slew_rate(self) -> float:
        """Largest |dV_amp/dt| [V/s], eq (22): I_max/Cap."""
        return self.I_max / self.capacitance


@dataclass(frozen=True)
class Controller:
    """PID position controller and valve split, eqs (25)-(26) of [1].

    Gains are SI: the paper's K_p = 9 V/mm is 9000 V/m here, so 1 mm of error gives 9 V
    (docs/model.md: the gains only make sense with the error in mm; in SI this is automatic).
    """

    K_p: float = quantity(9000.0, "V/m", "K_p", "proportional gain, eq (25): 9 V/mm (Table 4)")
    K_I: float = quantity(450e3, "V/(m*s)", "K_I", "integral gain, eq (25): 450 V/(mm s) (Table 4)")
    K_D: float = quantity(12.0, "V*s/m", "K_D", "derivative gain, eq (25): 0.012 V s/mm (Table 4)")
    u_max: float = quantity(5.0, "V", "u_max", "output saturation +-u_max of the PID, eq (25) (Table 4)")
    filter_coefficient: float = quantity(
        7500.0,
        "1/s",
        "N",
        "derivative filter K_D s N/(s + N), the 'filter coefficient' of Simulink's PID block. Not in [1]. "
        "7500 1/s = 10 K_p/K_D: Astrom-Hagglund's filter T_d/N with N = 10 (typical 2-20) on "
        "T_d = K_D/K_p = 1.33 ms [5]. Not Simulink's default 100 1/s [4]: the position loop crosses "
        "over near K_p * (dv/dV_c) ~ 500 rad/s, so with N = 100 the printed K_D would act only as a "
        "1.2 V/mm proportional term there and add no damping; a tuned K_D implies a filter above the "
        "crossover. N = 100 gives 39 % overshoot on the 0.5 mm step (see the report)",
    )
    anti_windup: str = _choice(
        "none",
        ("none", "clamping"),
        "integrator anti-windup: 'none' is Simulink's PID default [4] (the paper prints none); "
        "'clamping' stops integrating while the output saturates and the error drives it further",
    )
    split: str = _choice(
        "error",
        ("error", "output"),
        "valve split, eq (26): 'error' (the paper's) drives the left valve with u for e >= 0 and the right "
        "one with -u for e <= 0; 'output' drives the left one with max(u, 0), the right one with max(-u, 0)",
    )
    split_width_error: float = quantity(
        0.5e-6,
        "m",
        "e_s",
        "smoothing of the 'error' split: weight (1 + tanh(e/e_s))/2; 0.5 um (0.05 % of the stroke) keeps "
        "the switch integrable. It is not negligible at a held set point, where the error split hunts: "
        "on the 1 mm step e_s = 0.05 / 0.5 / 5 um gives a steady-state error of -6.5 / -2.8 / -2.0 um and "
        "a 2 % settling time of 9.0 / 6.1 / 6.1 ms (rise time and openings unchanged)",
    )
    split_width_output: float = quantity(
        0.01, "V", "u_s", "smoothing of the 'output' split: max(u, 0) ~ (u + sqrt(u^2 + u_s^2))/2"
    )
    structure: str = _choice(
        "pid",
        STRUCTURES,
        "controller structure around the pre-compression dead band (docs/model.md, controller structures): "
        "'pid' eq (25) as printed; 'pi' the same without the derivative term (K_D unused, the paper's "
        "Figure 14 compares the two); '+ci' conditional integration: the integrator rate e is weighted "
        "by q/(1 + q), q = (e/e_I)^4 (integrator_band e_I), so it is frozen (or bled at integrator_bleed) "
        "inside |e| < e_I, and it stops while the output saturates or the valve it drives sits on its "
        "open stop x_max with the error driving it further (anti-windup for the split; it replaces "
        "anti_windup); '+dbc' dead-band compensation: both amplifier inputs are offset by "
        "g (k_rb (x_min + x0) - (p_null - p_T) pi d^2/4)/(K_dv K_a), the command that brings each "
        "bender to the edge of cracking its seat at null, computed from the design (g = "
        "compensation_gain <= 1). Default 'pid': the paper's controller",
    )
    integrator_band: float = quantity(
        5e-6,
        "m",
        "e_I",
        "error band of conditional integration ('+ci'): inside |e| < e_I the integrator is frozen (or "
        "bled). 5 um: a quarter of the 2 %-of-stroke hold-ripple bound (20 um on 1 mm) and half of the "
        "+-1 % steady-state error bound, so a hold frozen inside it meets both",
    )
    integrator_bleed: float = quantity(
        0.0,
        "1/s",
        "lambda_I",
        "rate at which the integrator decays inside the band of conditional integration, dI/dt = "
        "-lambda_I I; 0 (default) freezes it (a bled integrator lets the held force go and the spool "
        "drift onto the band's edge)",
    )
    compensation_gain: float = quantity(
        0.25,
        "",
        "g",
        "fraction g in [0, 1] of the computed dead band applied as the offset of '+dbc'. <= 1 so that "
        "both valves stay seated at null on the nominal bender. 0.25: the hysteresis remnant after "
        "motion already uses 3.0 N of the paper design's 3.3 N fail-safe margin, and on its 1 mm step "
        "g = 0.5 lifts a valve at null after motion (q_null 0.07 L/min against 0.03 at g = 0.25, "
        "0.15 at g = 0.9)",
    )
    compensation_voltage: float | None = quantity(
        None,
        "V",
        "V_db",
        "the dead band [V at the bender] that '+dbc' compensates; default: computed from the nominal "
        "design, (k_rb (x_min + x0) - (p_null - p_T) pi d^2/4)/K_dv. The bands over [unknowns] freeze "
        "it at the nominal design's value while they vary k_rb and x0, as a controller set up for the "
        "nominal bender meets a stiffer one",
    )

    def __post_init__(self):
        if not 0.0 <= self.compensation_gain <= 1.0:
            raise ValueError(
                f"[controller].compensation_gain = {self.compensation_gain!r}: must be in [0, 1] "
                f"(above 1 the offset opens both valves at null)"
            )
        if not self.integrator_band > 0.0:
            raise ValueError(f"[controller].integrator_band = {self.integrator_band!r}: must be > 0 m")
        if self.compensation_voltage is not None and not self.compensation_voltage >= 0.0:
            raise ValueError(
                f"[controller].compensation_voltage = {self.compensation_voltage!r}: must be >= 0 V"
            )
        if not self.integrator_bleed >= 0.0:
            raise ValueError(f"[controller].integrator_bleed = {self.integrator_bleed!r}: must be >= 0 1/s")

    @property
    def derivative(self) -> bool:
        """Whether the structure has the derivative term of eq (25)."""
        return self.structure.split("+")[0] == "pid"

    @property
    def conditional_integration(self) -> bool:
        """Whether the structure integrates conditionally ('+ci')."""
        return "ci" in self.structure.split("+")[1:]

    @property
    def compensated(self) -> bool:
        """Whether the structure offsets the commands by the dead band ('+dbc')."""
        return "dbc" in self.structure.split("+")[1:]


@dataclass(frozen=True)
class Solver:
    """Integrator settings (not physics)."""

    method: str = _choice(
        "rodas4",
        ("rodas4", "BDF", "Radau", "LSODA"),
        "'rodas4': the compiled adaptive Rosenbrock method (Hairer-Wanner RODAS, order 4(3), L-stable, "
        "finite-difference Jacobian every step); the others: scipy.integrate.solve_ivp on the compiled "
        "right-hand side (slower, for cross-checks)",
    )
    rtol: float = quantity(
        1e-4,
        "",
        "rtol",
        "relative tolerance of the local error; 1e-4 with atol 1e-5 moves no metric of the paper's "
        "steps by more than 0.2 % against a 1e-9 reference (tests/physics/transient/test_solver_numerics.py)",
    )
    atol: float = quantity(
        1e-5,
        "",
        "atol",
        "absolute tolerance as a fraction of each state's nominal scale (X_max, v_max, p_P, x_max, V_max, ...; "
        "see explorer.physics.transient.model.STATES)",
    )
    max_step: float = quantity(1e-4, "s", "h_max", "largest step; 1e-4 s is the paper's fixed step")
    first_step: float = quantity(
        1e-7, "s", "h_0", "first step after the start and after every demand discontinuity"
    )
    max_steps: int = quantity(2_000_000, "", "n_max", "give up (success = False) after this many steps")
    output_step: float = quantity(
        1e-5, "s", "dt_out", "sampling of the time history (dense output, not a step size)"
    )


def as_dict(obj, prefix: str) -> dict:
    """``{"prefix.field": value}`` of a parameter dataclass."""
    return {f"{prefix}.{f.name}": getattr(obj, f.name) for f in fields(obj)}


def units_of(obj, prefix: str) -> dict:
    """``{"prefix.field": SI unit}`` of a parameter dataclass ("" for options)."""
    return {f"{prefix}.{f.name}": f.metadata.get("unit", "") for f in fields(obj)}
