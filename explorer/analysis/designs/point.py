"""One design through the simplified model and the constraints (numpy only, no pandas, no numba:
``explorer evaluate`` starts fast). The sweep and ranking of a whole study are in
:mod:`explorer.analysis.survey.study_survey`.

Quantities passed to these functions are SI floats, or strings with a unit (``"0.1 mm^2"``);
tables come back in display units with the unit in each column name.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from explorer.core.errors import StudyError
from explorer.core.units import DISPLAY_FACTOR, parse_quantity
from explorer.inputs.study import Study
from explorer.physics.constraints import (
    BIT,
    PINNED_X0_RULES,
    Stage,
    evaluate_arrays,
    violated_names,
    x0_free,
    x0_of_rule,
    x0_seat_force,
)
from explorer.physics.params import Bender

__all__ = ["Design", "evaluate", "make_design", "resolve_x0", "study_x0", "design_columns", "design_record"]


@dataclass(frozen=True)
class Design:
    """One pilot-stage design (SI): fixed-orifice area, nozzle diameter, bender, pre-compression."""

    A_r0: float
    d: float
    bender: Bender
    x0: float

    def __post_init__(self):
        # quantities may be given as strings with units ("0.1 mm^2", "58 um"): SI floats here
        for name, unit in (("A_r0", "m^2"), ("d", "m"), ("x0", "m")):
            value = getattr(self, name)
            if isinstance(value, str):
                object.__setattr__(self, name, _si(value, unit, name, positive=name != "x0"))
        if not isinstance(self.bender, Bender):
            raise StudyError(
                f"Design.bender: {self.bender!r} is not a Bender; make_design(study, ..., "
                'bender="CMBR08") takes a catalog name'
            )

    @property
    def label(self) -> str:
        return (
            f"{self.bender.name} A_r0={self.A_r0 * 1e6:.4g} mm² d={self.d * 1e3:.4g} mm "
            f"x0={self.x0 * 1e3:.4g} mm"
        )


def _si(value, unit: str, name: str, *, positive: bool = True) -> float:
    """A design quantity in SI from a float [SI] or a unit string; > 0 (``positive``) or >= 0."""
    if isinstance(value, str):
        v = parse_quantity(value, unit, name)
    else:
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise StudyError(f"{name}: {value!r} is not a number or a quantity string") from None
    if not np.isfinite(v) or v < 0 or (positive and v == 0):
        raise StudyError(f"{name}: {value!r} must be {'> 0' if positive else '>= 0'} [{unit}]")
    return v


def study_x0(study: Study, A_r0, d, benders, rule: str | None = None) -> np.ndarray:
    """x0 [m] of designs (broadcast A_r0 [m^2] and d [m], a sequence of benders) under ``rule``
    (default the study's x0 rule): "fail-safe" eq (34), "minimum" eq (32), "free" the free x0
    rule (:func:`explorer.physics.constraints.x0_free`, the sweep's choice, on the study's
    ``x0_points`` axis; its lower bound where no x0 is feasible); a range of values: the fail-safe
    value when the fail-safe constraint is on, else the range's smallest value. The one place a
    study's x0 rule becomes a value."""
    benders = list(benders)
    A = np.atleast_1d(np.asarray(A_r0, dtype=float))
    D = np.atleast_1d(np.asarray(d, dtype=float))
    n = max(A.size, D.size, len(benders))
    A, D = np.broadcast_to(A, (n,)), np.broadcast_to(D, (n,))
    benders = benders * n if len(benders) == 1 else benders
    F = np.array([b.F_b_max for b in benders], dtype=float)
    K = np.array([b.k_rb for b in benders], dtype=float)
    L = np.array([b.L_max for b in benders], dtype=float)
    stage = study.stage()
    ds = study.design_space
    rule = rule or ds.x0_rule
    if rule == "free":
        x0, _ = x0_free(stage, A, D, L, F, K, fail_safe=study.fail_safe, n=ds.x0_points)
        return np.asarray(x0, dtype=float)
    if rule is None and study.fail_safe:
        rule = "fail-safe"
    if rule is None:
        return np.full(n, float(ds.x0.values().min()))
    return np.asarray(
        np.broadcast_to(x0_of_rule(stage, rule, D, F, K, fail_safe=study.fail_safe), (n,)), dtype=float
    ).copy()


def resolve_x0(study: Study, d: float, bender: Bender, x0=None, *, A_r0: float | None = None) -> float:
    """x0 [m]: the value given (a length, or the name of a rule: "fail-safe" eq (34), "minimum"
    the smallest x0 >= 0 meeting (32), "free" the free x0 rule), else the study's x0 rule
    (:func:`study_x0`). The free rule needs ``A_r0``; without it, its lower bound."""
    rule = x0.strip() if isinstance(x0, str) and x0.strip() in ("free", *PINNED_X0_RULES) else None
    if x0 is not None and rule is None:
        return _si(x0, "m", "x0", positive=False)
    rule = rule or study.design_space.x0_rule
    if rule == "free" and A_r0 is None:
        return float(
            x0_of_rule(study.stage(), "free", d, bender.F_b_max, bender.k_rb, fail_safe=study.fail_safe)
        )
    return float(study_x0(study, 1.0 if A_r0 is None else A_r0, d, [bender], rule)[0])


def make_design(study: Study, *, A_r0, d, bender, x0=None) -> Design:
    """A :class:`Design` from SI floats or unit strings and a bender name (or Bender)."""
    A = _si(A_r0, "m^2", "A_r0")
    D = _si(d, "m", "d")
    b = bender if isinstance(bender, Bender) else study.catalog[bender]
    return Design(A, D, b, resolve_x0(study, D, b, x0, A_r0=A))


def design_columns(stage: Stage, A_r0, d, benders, x0, *, fail_safe: bool) -> dict:
    """The design-table columns (one row per element of the broadcast inputs, display units) as a
    dict of arrays: :func:`explorer.analysis.survey.ranking.design_table` is its pandas table; ``evaluate`` of one
    design needs no pandas.

    ``benders`` is a sequence of :class:`explorer.physics.params.Bender`, one per design.
    """
    A_r0 = np.atleast_1d(np.asarray(A_r0, dtype=float))
    n = A_r0.size
    d = np.broadcast_to(np.asarray(d, dtype=float), (n,))
    x0 = np.broadcast_to(np.asarray(x0, dtype=float), (n,))
    L = np.array([b.L_max for b in benders], dtype=float)
    F = np.array([b.F_b_max for b in benders], dtype=float)
    K = np.array([b.k_rb for b in benders], dtype=float)
    o = evaluate_arrays(stage, A_r0, d, L, F, K, x0, fail_safe=fail_safe)
    seat = np.asarray(x0_seat_force(stage, d, F), dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):  # x0 = 0: no seat margin (-inf)
        seat_margin = 1.0 - seat / (K * x0)
    # no real operating point (p_r <= p_T): the design-point pressures and flow are not physical
    for name in ("p_l", "p_r", "qvr_max"):
        o[name] = np.where(o["violated_bits"] & BIT["operating_point"], np.nan, o[name])
    f = DISPLAY_FACTOR
    return {
        "bender": [b.name for b in benders],
        "A_r0_mm2": A_r0 * f["mm2"],
        "d_mm": d * f["mm"],
        "x0_mm": x0 * f["mm"],
        "x_max_mm": o["x_max"] * f["mm"],
        "qvr_max_lpm": o["qvr_max"] * f["lpm"],
        "stroke_margin_um": o["stroke_margin"] * f["um"],
        "force_margin_N": o["force_margin"],
        "meter_ratio": o["meter_ratio"],
        "q_null_lpm": o["q_null"] * f["lpm"],
        "x_null_um": o["x_null"] * f["um"],
        "p_l_bar": o["p_l"] * f["bar"],
        "p_r_bar": o["p_r"] * f["bar"],
        "F_flow0_N": o["F_flow0"],
        "x0_failsafe_mm": o["x0_failsafe"] * f["mm"],
        # the seat at null after motion (explorer.physics.constraints.x0_seat_force): the x0 that
        # holds it, and the relative margin 1 - F_seat/(k_rb x0) the free x0 rule weighs
        "x0_seated_mm": seat / K * f["mm"],
        "seat_margin": seat_margin,
        "Q_max_lpm": np.full(n, stage.Q_max * f["lpm"]),
        "L_max_um": L * f["um"],
        "F_b_max_N": F,
        "k_rb_N_per_um": K * 1e-6,
        "g_operating_point": o["g_operating_point"],
        "g_stroke": o["g_stroke"],
        "g_force": o["g_force"],
        "g_meter": o["g_meter"],
        "g_fail_safe": o["g_fail_safe"],
        "feasible": o["feasible"],
        "violated": violated_names(o["violated_bits"]),
    }


def design_record(row) -> dict:
    """A design-table row as a JSON-ready dict (``violated`` as a list)."""
    out = {}
    for k, v in row.items():
        if isinstance(v, (np.floating, float)):
            v = float(v)
            out[k] = v if np.isfinite(v) else None
        elif isinstance(v, (np.integer,)):
            out[k] = int(v)
        elif isinstance(v, (np.bool_, bool)):
            out[k] = bool(v)
        else:
            out[k] = v
    out["violated"] = [s for s in str(out.get("violated", "") or "").split(";") if s]
    return out


def evaluate(study: Study, *, A_r0, d, bender, x0=None) -> dict:
    """Every output and margin of one design, in display units (the ``evaluate --json`` keys).

    Parameters
    ----------
    study : Study
    A_r0 : float [m^2] or str ("0.1 mm^2")
    d : float [m] or str ("1 mm")
    bender : str or Bender
    x0 : float [m], str, or None for the study's x0 rule
    """
    des = make_design(study, A_r0=A_r0, d=d, bender=bender, x0=x0)
    cols = design_columns(study.stage(), des.A_r0, des.d, [des.bender], des.x0, fail_safe=study.fail_safe)
    return design_record({k: v[0] for k, v in cols.items()})
