"""Calibration: fit the full model's open parameters to measured responses, say how well the
data determine them, predict what was not fitted, and re-check what the fit implies.

The parameters the paper [1] leaves open (the derivative filter, the Bouc-Wen hysteresis, the
amplifier's damping and natural frequency, the oil's stiffness and air; :mod:`explorer.physics.unknowns`)
move the dynamic predictions, and no datasheet prints them. Once a prototype has been measured
on the rig, its step and sine responses fix some of them. This module

* fits a chosen subset by weighted least squares on the full model
  (:func:`scipy.optimize.least_squares`, trust-region reflective within the declared ranges),
  the residual of every datum being (model - measured)/uncertainty, from several seeded starts
  (the nominal point and a scrambled Sobol sample, :mod:`scipy.stats.qmc`);
* reports each estimate with a 95 % interval: from the Jacobian at the optimum (linearised,
  covariance s^2 (J^T J)^-1 with s^2 = max(1, chi^2/(m - p)), so that a model that cannot
  match the data within their uncertainty widens the interval instead of narrowing it), and a
  profile interval (the others refitted at fixed values across the range, the interval where
  chi^2 rises by less than 3.84 s^2, the 95 % point of chi^2 with one degree of freedom [2])
  wherever the linearised one is unreliable: wider than the range, reaching a bound, or from
  a singular J;
* says in words which parameters the data determine and which they do not (a flat profile),
  and which pairs they only determine together (|correlation| >= 0.9);
* predicts held-out tests (``holdout``), the honest measure of a calibration;
* re-checks the consequences with the fitted values: the null leakage after motion, the hold
  ripple and the hysteresis remnant against the fail-safe margin of eq (34).

Data (time histories and metric tables) come from :mod:`explorer.inputs.calibration_file`; simulations run
through a ``mapper`` (serial here; the command line passes a process pool), so a fit on two
cores evaluates the perturbed points of one Jacobian side by side.

References
----------
.. [1] P. Tamburrano et al., Energies 13(9) 2267, 2020. doi:10.3390/en13092267
.. [2] D. J. Venzon, S. H. Moolgavkar, "A method for computing profile-likelihood-based
   confidence intervals", Applied Statistics 37(1) 87-94, 1988; and A. Raue et al.,
   "Structural and practical identifiability analysis of partially observed dynamical models
   by exploiting the profile likelihood", Bioinformatics 25(15) 1923-1929, 2009: a parameter
   whose profile stays below the threshold over its whole range is practically
   non-identifiable from those data.
"""

from __future__ import annotations

import dataclasses
import math
import textwrap
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from joblib import Parallel, delayed
from scipy import optimize
from scipy.stats import chi2 as chi2_dist
from scipy.stats import qmc

from explorer.analysis.designs.full_model import design_system as _design_system
from explorer.core.errors import StudyError
from explorer.core.units import DISPLAY_FACTOR
from explorer.core.workers import loky_kwargs
from explorer.inputs.calibration_file import (
    CalibrationData,
    CalibrationSpec,
    HistoryDatum,
    MetricDatum,
    load_calibration,
    study_unknowns,
)
from explorer.inputs.study.requirements import study_requirements
from explorer.physics.transient import simulate
from explorer.physics.transient.system import FRAME_COLUMNS
from explorer.physics.unknowns import (
    DEFAULT_UNKNOWNS,
    Unknown,
    apply_unknowns,
    nominal_values,
    unknown_by_name,
)

__all__ = [
    "MetricDatum",
    "HistoryDatum",
    "CalibrationData",
    "CalibrationResult",
    "fit",
    "calibrate",
    "measured_system",
    "consequence_bounds",
    "synthetic_data",
    "serial_mapper",
    "pool_mapper",
    "remnant_check",
    "calibrated_study",
    "CHI2_95_1DOF",
    "NAN_PENALTY",
    "FAIL_PENALTY",
    "CORRELATION_LIMIT",
]

#: 95 % point of chi^2 with one degree of freedom: the profile threshold (scipy.stats.chi2.ppf(0.95, 1))
CHI2_95_1DOF = 3.841458820694124
#: normalised residual of a datum whose model value is NaN (a set point never reached where the
#: rig reached it): 30 standard uncertainties, far outside any fit, finite for the optimiser
NAN_PENALTY = 30.0
#: normalised residual of every datum of a test whose simulation failed
FAIL_PENALTY = 100.0
#: |correlation| from which two estimates are reported as determined only together
CORRELATION_LIMIT = 0.9
#: a fit is a misfit when chi^2 lies above the 99 % point of chi^2 with m - p degrees of freedom
#: (the data disagree with every parameter value more than their uncertainty allows) and the
#: reduced chi^2 is above MISFIT_REDUCED (well above 1, not only a chance excess of a small fit)
MISFIT_PERCENTILE = 0.99
MISFIT_REDUCED = 2.0
#: undetermined parameters up to which the spread of the predictions is taken at every corner
#: of their box (2^k points); above it at as many scrambled Sobol points
_SPREAD_CORNERS_MAX = 3
#: stopping rules of every least-squares solve: chi^2 is needed to about 1e-3 of itself (the
#: profile threshold is 3.84, a chi^2 of a few units moves by a few thousandths) and the
#: parameters to 1e-2 of their range (half the finite-difference step: a finer step is below
#: what the Jacobian resolves); scipy's defaults (1e-8) would spend most evaluations below the
#: noise, and along an undetermined direction the solver would otherwise creep on
_TOLERANCES = {"ftol": 1e-3, "xtol": 1e-2, "gtol": 1e-6}
#: a profile point needs chi^2 only to a few hundredths (its threshold is 3.84 s^2), and each
#: refit starts from its neighbour's solution: a few iterations at 1e-2
_PROFILE_TOLERANCES = {"ftol": 1e-2, "xtol": 1e-2, "gtol": 1e-6}
#: frame column -> (SI key of the history, display suffix)
_FRAME = {col: (key, unit) for col, _src, key, unit in FRAME_COLUMNS}


def serial_mapper(fn: Callable, args: Sequence[tuple]) -> list:
    """Run ``fn(*a)`` for each ``a`` in this process, in order."""
    return [fn(*a) for a in args]


def pool_mapper(jobs: int) -> Callable:
    """A mapper running ``fn(*a)`` on ``jobs`` processes of joblib's loky pool (results in
    order; the pool is reused between calls). Fewer than two tasks run in this process."""

    def mapper(fn: Callable, args: Sequence[tuple]) -> list:
        if jobs < 2 or len(args) < 2:
            return serial_mapper(fn, args)
        return Parallel(n_jobs=jobs, backend="loky", **loky_kwargs())(delayed(fn)(*a) for a in args)

    return mapper


# ---- one simulation and its residuals ------------------------------------------------------


def _run_test(system, test, values: Mapping[str, float], unknowns, metrics: tuple, histories: tuple) -> dict:
    """Simulate ``test`` on ``system`` with ``values`` of the ``unknowns`` and compare with the
    data of that test. Returns the normalised residuals (model - data)/uncertainty, the model's
    values at the data and what the consequences need (null leakage, ripple, remnant)."""
    sysv = apply_unknowns(system, values, unknowns)
    res = simulate(sysv, test)
    out = {"success": bool(res.success), "message": res.message, "metrics": dict(res.metrics)}
    n = len(metrics) + sum(len(h) for h in histories)
    if not res.success:
        out["residuals"] = np.full(n, FAIL_PENALTY)
        out["model"] = np.full(n, math.nan)
        out["model_histories"] = [np.full(len(h), math.nan) for h in histories]
        out["remnant"] = None
        return out
    r, model, hists = [], [], []
    for m in metrics:
        v = float(res.metrics.get(m.metric, math.nan))
        model.append(v)
        r.append((v - m.value) / m.uncertainty if math.isfinite(v) else NAN_PENALTY)
    h = res.history()
    for hd in histories:
        key, unit = _FRAME[hd.signal]
        y = np.interp(hd.t, res.t, h[key] * DISPLAY_FACTOR[unit])
        hists.append(y)
        model.extend(y.tolist())
        r.extend(((y - hd.values) / hd.uncertainty).tolist())
    out["residuals"] = np.asarray(r, dtype=float)
    out["model"] = np.asarray(model, dtype=float)
    out["model_histories"] = hists
    out["remnant"] = remnant_check(sysv, h)
    return out


def remnant_check(system, history: Mapping[str, np.ndarray]) -> dict:
    """The hysteresis remnant at the end of a run against the fail-safe margin at null.

    With no voltage the bender's force is F_b = K_dv (V_amp - n) = -K_dv n, eq (23): a remnant
    n < 0 of the Bouc-Wen state, eq (24), pulls the valve open by K_dv |n|. The valve stays
    seated at null while that is less than the pre-compression force less the pressure force,
    k_rb x0 - (p_null - p_T) pi d^2/4, eqs (17)-(18), the margin that the fail-safe factor of
    eq (34) keeps "for hysteresis". Returns the opening force [N] of the worse valve, the margin
    [N] and whether the remnant lifts the valve.
    """
    n_end = min(float(history["n_l"][-1]), float(history["n_r"][-1]))
    F_open = system.bender.K_dv * max(-n_end, 0.0)
    p_null = system.null_pressure()
    margin = (
        system.bender.k_rb * system.x0
        - (p_null - system.operating_point.tank_pressure) * math.pi * system.d**2 / 4.0
    )
    return {"remnant_force_N": F_open, "failsafe_margin_N": margin, "lifts": bool(F_open > margin)}


# ---- the fit ------------------------------------------------------------------------------


class _Problem:
    """The least-squares problem in the unit cube of the fitted parameters' ranges (each in
    its scale), evaluating every test of one parameter vector, and of the p perturbed vectors of
    a Jacobian, in one batch through ``mapper``."""

    def __init__(
        self,
        system,
        data: CalibrationData,
        params: Sequence[Unknown],
        fixed: Mapping[str, float],
        mapper: Callable,
        diff_step: float,
    ):
        self.system, self.data, self.params, self.fixed = system, data, tuple(params), dict(fixed)
        self.mapper, self.h = mapper, float(diff_step)
        self.names = data.data_tests()
        self.per_test = {
            n: (
                tuple(m for m in data.metrics if m.test == n),
                tuple(hd for hd in data.histories if hd.test == n),
            )
            for n in self.names
        }
        self.unknowns = tuple(params) + tuple(u for u in _fixed_unknowns(fixed, params))
        self.n_sims = 0
        self._memo: dict[bytes, list[dict]] = {}

    def values(self, u) -> dict[str, float]:
        out = dict(self.fixed)
        for p, ui in zip(self.params, np.clip(u, 0.0, 1.0)):
            out[p.name] = p.from_unit(float(ui))
        return out

    def runs(self, us: Sequence[np.ndarray]) -> list[list[dict]]:
        """Every test at each of ``us`` (memoised: least_squares asks for the same point twice)."""
        todo, order = [], []
        for u in us:
            k = np.asarray(u, dtype=float).tobytes()
            if k not in self._memo and k not in order:
                order.append(k)
                vals = self.values(np.frombuffer(k))
                todo += [
                    (self.system, self.data.tests[n], vals, self.unknowns, *self.per_test[n])
                    for n in self.names
                ]
        if todo:
            flat = self.mapper(_run_test, todo)
            self.n_sims += len(todo)
            nt = len(self.names)
            for i, k in enumerate(order):
                self._memo[k] = flat[i * nt : (i + 1) * nt]
        return [self._memo[np.asarray(u, dtype=float).tobytes()] for u in us]

    @staticmethod
    def stack(runs: list[dict]) -> np.ndarray:
        return np.concatenate([r["residuals"] for r in runs]) if runs else np.zeros(0)

    def fun(self, u) -> np.ndarray:
        return self.stack(self.runs([u])[0])

    def jac(self, u, free: Sequence[int] | None = None) -> np.ndarray:
        """Forward differences of step ``diff_step`` in the unit cube (backwards at the upper
        bound), all columns in one batch."""
        free = range(len(self.params)) if free is None else free
        u = np.asarray(u, dtype=float)
        steps, pts = [], []
        for j in free:
            h = self.h if u[j] + self.h <= 1.0 else -self.h
            v = u.copy()
            v[j] += h
            steps.append(h)
            pts.append(v)
        r0 = self.fun(u)
        cols = [(self.stack(rr) - r0) / h for rr, h in zip(self.runs(pts), steps)]
        return np.column_stack(cols) if cols else np.zeros((r0.size, 0))


def _fixed_unknowns(fixed: Mapping[str, float], params):
    """The Unknowns (of the default list) of the ``fixed`` values not among ``params``."""
    names = {p.name for p in params}
    return [unknown_by_name(n, DEFAULT_UNKNOWNS) for n in fixed if n not in names]


@dataclass
class CalibrationResult:
    """Outcome of :func:`fit`.

    parameters: one row per fitted parameter (nominal, estimate, 95 % interval and how it was
    found, whether the data determine it, a sentence); residuals: one row per datum (measured,
    uncertainty, model at nominal and fitted, normalised residuals, ``holdout``); correlation:
    of the estimates; profiles: name -> table of the profile; starts: each start and where it
    ended; consequences: per test the null leakage, ripple and remnant check at nominal and
    fitted; warnings: sentences; values: fitted values [SI] by name; study: the calibrated
    study (when :func:`fit` was given one), which takes only the values the data determine
    (``calibrated_values``; the ``undetermined`` ones keep the study's value).
    """

    parameters: pd.DataFrame
    residuals: pd.DataFrame
    correlation: pd.DataFrame
    profiles: dict
    starts: pd.DataFrame
    consequences: pd.DataFrame
    warnings: list
    values: dict
    chi2_nominal: float
    chi2_fit: float
    n_fit_points: int
    n_simulations: int
    wall_s: float
    holdout: tuple = ()
    holdout_summary: dict = field(default_factory=dict)
    study: object = None
    unknowns: tuple = ()
    undetermined: tuple = ()
    calibrated_values: dict = field(default_factory=dict)
    fit_histories: dict = field(default_factory=dict, repr=False)
    #: {} for a fit that matches its data; else reduced_chi2, p_value, dof and ``worst`` (the
    #: data that disagree most: test, quantity, normalised residual at the fit)
    misfit: dict = field(default_factory=dict)
    #: full-model tests run by each stage of the fit: starts, covariance, profiles,
    #: determined_refit (the determined subset alone), predictions (every test at nominal, fit,
    #: calibrated study and across the undetermined parameters)
    simulations_by_stage: dict = field(default_factory=dict)

    def statements(self) -> list[str]:
        """What the data determine, one sentence a parameter."""
        return list(self.parameters["statement"])

    def correlation_statements(self) -> list[str]:
        """The pairs the data determine only together (|correlation| >= CORRELATION_LIMIT), one
        sentence a pair."""
        return _strong_pairs(self.correlation)

    def summary_lines(self) -> list[str]:
        """The console summary (each line at most about 120 characters)."""
        p = len(self.parameters)
        dof = max(self.n_fit_points - p, 1)
        lines = [
            f"fit of {p} parameters to {self.n_fit_points} data points: chi^2 {self.chi2_nominal:.4g} at nominal "
            f"-> {self.chi2_fit:.4g} fitted (reduced {self.chi2_fit / dof:.3g}); "
            f"{self.n_simulations} simulations, {self.wall_s:.1f} s"
        ]
        for s in self.statements() + _strong_pairs(self.correlation):
            lines += textwrap.wrap(s, width=150, initial_indent="  ", subsequent_indent="    ")
        if self.holdout:
            hs = self.holdout_summary
            lines.append(
                f"hold-out prediction ({', '.join(self.holdout)}): rms normalised residual "
                f"{hs['rms_nominal']:.3g} at nominal -> {hs['rms_calibrated']:.3g} with the calibrated study "
                f"(1 = within the measurement's uncertainty)"
            )
            for s in hs.get("lines", []):
                lines += textwrap.wrap(s, width=150, initial_indent="  ", subsequent_indent="    ")
        for w in self.warnings:
            lines += textwrap.wrap(f"warning: {w}", width=150, subsequent_indent="  ")
        return lines


def _strong_pairs(corr: pd.DataFrame) -> list[str]:
    out = []
    names = list(corr.columns)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            c = float(corr.loc[a, b])
            if math.isfinite(c) and abs(c) >= CORRELATION_LIMIT:
                out.append(
                    f"{a} and {b} are {'' if c > 0 else 'anti-'}correlated ({c:+.2f}): the data fix a "
                    f"combination of the two better than either"
                )
    return out


def _fmt(u: Unknown, v: float) -> str:
    return f"{v:.4g}{(' ' + u.unit) if u.unit else ''}"


def _interval_from_profile(grid: np.ndarray, chi2: np.ndarray, chi2_min: float, delta: float, u_best: float):
    """(lo, hi, closed_lo, closed_hi) in the unit cube: the connected region around ``u_best``
    where the profile stays below chi2_min + delta, crossings interpolated linearly."""
    order = np.argsort(grid)
    g, c = grid[order], chi2[order]
    thr = chi2_min + delta
    i0 = int(np.argmin(np.abs(g - u_best)))
    lo, closed_lo = g[0], False
    for i in range(i0, 0, -1):
        if c[i - 1] > thr >= c[i]:
            lo = g[i - 1] + (thr - c[i - 1]) * (g[i] - g[i - 1]) / (c[i] - c[i - 1])
            closed_lo = True
            break
    hi, closed_hi = g[-1], False
    for i in range(i0, len(g) - 1):
        if c[i + 1] > thr >= c[i]:
            hi = g[i] + (thr - c[i]) * (g[i + 1] - g[i]) / (c[i + 1] - c[i])
            closed_hi = True
            break
    return float(lo), float(hi), closed_lo, closed_hi


def fit(
    system,
    data: CalibrationData,
    params: Sequence[Unknown],
    *,
    holdout: Sequence[str] = (),
    fixed: Mapping[str, float] | None = None,
    starts: int = 4,
    seed: int = 0,
    diff_step: float = 0.02,
    max_nfev: int = 40,
    profile: str = "auto",
    profile_points: int = 7,
    mapper: Callable = serial_mapper,
    requirements: Mapping[str, float] | None = None,
    study=None,
) -> CalibrationResult:
    """Fit ``params`` (Unknowns, each within its ``[low, high]``) of ``system`` (a
    TransientSystem of the measured design) to ``data``.

    holdout: names of tests left out of the fit and predicted; fixed: values [SI] of other
    unknowns held during the fit; starts: the nominal point plus ``starts - 1`` scrambled Sobol
    points (``seed``); diff_step: finite-difference step in the unit cube of each range;
    max_nfev: residual evaluations per start; profile: ``"auto"`` (profile intervals where the
    linearised interval is unreliable), ``"all"`` or ``"none"``; requirements: bounds for the
    consequences, ``{"q_null_lpm": max per valve [L/min], "hold_ripple_um": max [um]}``;
    study: the study the system came from (the result's ``study`` is then the calibrated one).
    """
    t0 = time.perf_counter()
    params = tuple(params)
    if not params:
        raise ValueError("fit needs at least one parameter")
    holdout = tuple(holdout)
    unknown_tests = [n for n in holdout if n not in data.tests]
    if unknown_tests:
        raise ValueError(
            f"holdout names tests the data do not declare: {', '.join(unknown_tests)}; "
            f"declared: {', '.join(data.tests)}"
        )
    fit_names = [n for n in data.data_tests() if n not in holdout]
    if not fit_names:
        raise ValueError("no measured test is left to fit once the hold-out tests are removed")
    fixed = dict(fixed or {})
    nominal = nominal_values(system, params)
    fdata = data.subset(fit_names)
    prob = _Problem(system, fdata, params, fixed, mapper, diff_step)
    m, p = fdata.n_points, len(params)
    u_nom = np.array([min(max(u.to_unit(nominal[u.name]), 0.0), 1.0) for u in params])

    # ---- multistart
    u0s = [u_nom]
    if starts > 1:
        sob = qmc.Sobol(d=p, scramble=True, seed=seed)
        u0s += list(sob.random(starts - 1))
    start_rows, best = [], None
    for k, u0 in enumerate(u0s):
        if best is not None and best[0] <= max(m - p, 1):
            # reduced chi^2 <= 1: the best start already matches the data within their uncertainty;
            # another start could only find an equally good point, which the profiles below report
            start_rows.append(
                {
                    "start": k,
                    "chi2": math.nan,
                    "status": 0,
                    "message": "skipped: fit already within the data's uncertainty",
                }
            )
            continue
        sol = optimize.least_squares(
            prob.fun,
            np.asarray(u0, dtype=float),
            jac=prob.jac,
            bounds=(0.0, 1.0),
            method="trf",
            x_scale=1.0,
            max_nfev=max_nfev,
            **_TOLERANCES,
        )
        cost = float(sol.fun @ sol.fun)
        row = {"start": k, "chi2": cost, "status": int(sol.status), "message": sol.message}
        row.update({f"{u.name}_start": u.from_unit(float(a)) for u, a in zip(params, u0)})
        row.update({u.name: u.from_unit(float(a)) for u, a in zip(params, sol.x)})
        start_rows.append(row)
        if best is None or cost < best[0]:
            best = (cost, sol)
    chi2_fit, sol = best
    stages = {"starts": prob.n_sims}
    u_best = np.clip(sol.x, 0.0, 1.0)
    chi2_nom = float(np.sum(prob.fun(u_nom) ** 2))

    # ---- linearised covariance in the unit cube
    J = prob.jac(u_best)
    s2 = max(1.0, chi2_fit / (m - p)) if m > p else 1.0
    JTJ = J.T @ J
    cov = np.linalg.pinv(JTJ) * s2
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    singular = np.linalg.matrix_rank(JTJ, tol=1e-10 * max(np.abs(JTJ).max(), 1e-300)) < p
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    corr_df = pd.DataFrame(corr, index=[u.name for u in params], columns=[u.name for u in params])

    stages["covariance"] = prob.n_sims - sum(stages.values())
    # ---- profiles where the linear interval cannot be trusted
    delta = CHI2_95_1DOF * s2
    rows, profiles, box = [], {}, []

    def reliable_interval(j):
        lo_u, hi_u = u_best[j] - 1.96 * sd[j], u_best[j] + 1.96 * sd[j]
        at_bound = u_best[j] <= 1e-3 or u_best[j] >= 1 - 1e-3
        ok = (
            not singular
            and math.isfinite(sd[j])
            and sd[j] > 0
            and lo_u >= 0.0
            and hi_u <= 1.0
            and not at_bound
        )
        return ok, lo_u, hi_u, at_bound

    to_profile = [
        j for j in range(p) if profile == "all" or (profile == "auto" and not reliable_interval(j)[0])
    ]
    # every profile's grid with the others held at the optimum, in one batch: the walks below
    # start from these (an upper bound of the profile: a point below the threshold needs no
    # refit), and one batch keeps both workers busy where point-by-point walks would not
    held = []
    for j in to_profile:
        for g in np.linspace(0.0, 1.0, profile_points):
            v = u_best.copy()
            v[j] = float(g)
            held.append(v)
    prob.runs(held)
    for j, u in enumerate(params):
        reliable, lo_u, hi_u, at_bound = reliable_interval(j)
        do_profile = j in to_profile
        method = "linearised"
        closed_lo, closed_hi = lo_u >= 0.0, hi_u <= 1.0
        if do_profile:
            grid, chi2 = _profile(prob, u_best, j, chi2_fit, delta, profile_points, max_nfev)
            profiles[u.name] = pd.DataFrame(
                {"u": grid, u.name: [u.from_unit(float(g)) for g in grid], "chi2": chi2}
            )
            lo_u, hi_u, closed_lo, closed_hi = _interval_from_profile(
                grid, chi2, min(chi2_fit, chi2.min()), delta, u_best[j]
            )
            method = "profile"
        lo_u, hi_u = max(lo_u, 0.0), min(hi_u, 1.0)
        box.append((lo_u, hi_u))
        est = u.from_unit(float(u_best[j]))
        lo, hi = u.from_unit(lo_u), u.from_unit(hi_u)
        if closed_lo and closed_hi:
            determined = "yes"
            statement = (
                f"the data fix {u.name} within {_fmt(u, lo)} to {_fmt(u, hi)} (95 %; best {_fmt(u, est)})"
            )
        elif closed_lo:
            determined = "lower bound only"
            statement = (
                f"the data bound {u.name} from below only: >= {_fmt(u, lo)} (95 %); any value up to the "
                f"range's end {_fmt(u, u.high)} fits"
            )
        elif closed_hi:
            determined = "upper bound only"
            statement = (
                f"the data bound {u.name} from above only: <= {_fmt(u, hi)} (95 %); any value down to "
                f"the range's end {_fmt(u, u.low)} fits"
            )
        else:
            determined = "no"
            statement = (
                f"the data do not determine {u.name}: every value in its range {_fmt(u, u.low)} to "
                f"{_fmt(u, u.high)} fits within their uncertainty (the estimate {_fmt(u, est)} means "
                f"nothing)"
            )
        rows.append(
            {
                "parameter": u.name,
                "field": u.field,
                "unit": u.unit,
                "nominal": nominal[u.name],
                "estimate": est,
                "low_95": lo,
                "high_95": hi,
                "interval": method,
                "determined": determined,
                "range_low": u.low,
                "range_high": u.high,
                "sd_unit_cube": float(sd[j]),
                "at_bound": bool(at_bound),
                "statement": statement,
            }
        )
    values = dict(fixed)
    values.update({u.name: u.from_unit(float(a)) for u, a in zip(params, u_best)})

    # only what the data determine goes into the calibrated study: an undetermined estimate is one of
    # many equally good values, and writing it would pass that arbitrariness on to every later run
    undetermined = tuple(r["parameter"] for r in rows if r["determined"] != "yes")
    und_idx = [j for j, u in enumerate(params) if u.name in undetermined]
    # the calibrated study's own point: the study's values for the undetermined parameters and the
    # determined ones refitted alone with those held (their best values where the study will run)
    u_cal = u_best.copy()
    u_cal[und_idx] = u_nom[und_idx]
    det_idx = [j for j in range(p) if j not in und_idx]
    stages["profiles"] = prob.n_sims - sum(stages.values())
    if und_idx and det_idx:
        u_cal = _refit_subset(prob, u_cal, det_idx, max_nfev)
    stages["determined_refit"] = prob.n_sims - sum(stages.values())
    for j, row in enumerate(rows):
        row["calibrated"] = params[j].from_unit(float(u_cal[j])) if j in det_idx else math.nan
        if j in det_idx and und_idx and not math.isclose(row["calibrated"], row["estimate"], rel_tol=1e-3):
            row["statement"] += (
                f"; calibrated study: {_fmt(params[j], row['calibrated'])} (refitted, the undetermined at the study's values)"
            )
    par_df = pd.DataFrame(rows)

    # ---- every test (fitted and held out) at nominal, at the fit, at the calibrated study and
    # across the undetermined parameters' intervals (the spread of what the calibrated study predicts)
    allp = _Problem(system, data.subset(data.data_tests()), params, fixed, mapper, diff_step)
    spread_us = _spread_points(u_cal, und_idx, box, seed)
    nom_runs, fit_runs, cal_runs, *spread_runs = allp.runs([u_nom, u_best, u_cal, *spread_us])
    resid = _residual_table(allp, nom_runs, fit_runs, holdout, cal_runs, spread_runs)
    hold_summary = _holdout_summary(resid, holdout, bool(undetermined))
    cons, warns = _consequences(allp.names, nom_runs, fit_runs, requirements or {}, cal_runs, spread_runs)
    misfit = _misfit(chi2_fit, m, p, resid)
    if misfit:
        warns.insert(0, misfit["sentence"])
    for u, row in zip(params, rows):
        if row["determined"] == "no":
            warns.append(
                f"{u.name} is not determined by these data: the fitted value is one of many, so the "
                f"calibrated study keeps the study's value; measure a test that moves it"
            )
    used = tuple(params) + tuple(_fixed_unknowns(fixed, params))
    kept = dict(fixed)
    kept.update({params[j].name: params[j].from_unit(float(u_cal[j])) for j in det_idx})
    calibrated = calibrated_study(study, kept, used) if study is not None else None
    fit_hist = {
        n: (allp.per_test[n][1], nr["model_histories"], fr["model_histories"])
        for n, nr, fr in zip(allp.names, nom_runs, fit_runs)
    }
    return CalibrationResult(
        parameters=par_df,
        residuals=resid,
        correlation=corr_df,
        profiles=profiles,
        starts=pd.DataFrame(start_rows),
        consequences=cons,
        warnings=warns,
        values=values,
        chi2_nominal=chi2_nom,
        chi2_fit=chi2_fit,
        n_fit_points=m,
        n_simulations=prob.n_sims + allp.n_sims,
        simulations_by_stage={**stages, "predictions": allp.n_sims},
        wall_s=time.perf_counter() - t0,
        holdout=holdout,
        holdout_summary=hold_summary,
        study=calibrated,
        unknowns=used,
        undetermined=undetermined,
        calibrated_values=kept,
        fit_histories=fit_hist,
        misfit=misfit,
    )


def _refit_subset(prob: _Problem, u: np.ndarray, free: Sequence[int], max_nfev: int) -> np.ndarray:
    """``u`` with the parameters ``free`` refitted (the others held), from their values in ``u``."""
    return _fit_free(prob, u.copy(), free, max_nfev, _TOLERANCES)[1]


def _fit_free(prob: _Problem, u: np.ndarray, free: Sequence[int], max_nfev: int, tolerances: dict):
    """(scipy's solution, ``u`` with its ``free`` entries replaced by the fit's, clipped to the unit
    cube): a bounded least-squares fit of the parameters ``free`` from their values in ``u``, the
    others held."""

    def full(v):
        w = u.copy()
        w[free] = v
        return w

    sol = optimize.least_squares(
        lambda v: prob.fun(full(v)),
        u[free],
        jac=lambda v: prob.jac(full(v), free),
        bounds=(0.0, 1.0),
        method="trf",
        max_nfev=max_nfev,
        **tolerances,
    )
    return sol, full(np.clip(sol.x, 0.0, 1.0))


def _profile(
    prob: _Problem, u_best: np.ndarray, j: int, chi2_min: float, delta: float, points: int, max_nfev: int
):
    """Profile of parameter j: chi^2 with u_j fixed on a grid of ``points`` across its range and the
    others refitted, walking outwards from the optimum (each refit starts from its neighbour's
    solution) and stopping on each side at the first point above chi2_min + delta."""
    grid = np.linspace(0.0, 1.0, points)
    out = {float(u_best[j]): chi2_min}
    for side in (grid[grid > u_best[j]], grid[grid < u_best[j]][::-1]):
        start = u_best.copy()
        for g in side:
            # the others held where they are first: that chi^2 bounds the profile's from above, so
            # a point already below the threshold needs no refit (the profile is below it too); an
            # undetermined parameter's profile then costs one evaluation a point instead of a fit
            held = start.copy()
            held[j] = float(g)
            c = float(np.sum(prob.fun(held) ** 2))
            if c > chi2_min + delta:
                c, held = _profile_point(prob, start, j, float(g), max_nfev)
            start = held
            out[float(g)] = c
            if c > chi2_min + delta:
                break
    g = np.array(sorted(out))
    return g, np.array([out[k] for k in g])


def _profile_point(prob: _Problem, u_start: np.ndarray, j: int, g: float, max_nfev: int):
    """(chi^2, u) with parameter j fixed at ``g`` (unit cube), the others refitted from ``u_start``."""
    free = [i for i in range(len(u_start)) if i != j]
    u = u_start.copy()
    u[j] = g
    if not free:
        return float(np.sum(prob.fun(u) ** 2)), u
    # warm-started from the neighbour's solution at a tolerance of 1e-2: a few iterations do
    sol, w = _fit_free(prob, u, free, max(3, max_nfev // 10), _PROFILE_TOLERANCES)
    return float(sol.fun @ sol.fun), w


def _spread_points(u_cal: np.ndarray, idx: Sequence[int], box: Sequence[tuple], seed: int) -> list:
    """Points (unit cube) across the intervals ``box[j]`` of the undetermined parameters ``idx``,
    the others at ``u_cal``: every corner for up to _SPREAD_CORNERS_MAX of them, else as many
    scrambled Sobol points (2^_SPREAD_CORNERS_MAX). No point when every parameter is determined."""
    if not idx:
        return []
    k = len(idx)
    if k <= _SPREAD_CORNERS_MAX:
        cube = np.array([[(c >> i) & 1 for i in range(k)] for c in range(2**k)], dtype=float)
    else:
        cube = qmc.Sobol(d=k, scramble=True, seed=seed).random(2**_SPREAD_CORNERS_MAX)
    out = []
    for row in cube:
        u = u_cal.copy()
        for c, j in zip(row, idx):
            lo, hi = box[j]
            u[j] = lo + c * (hi - lo)
        out.append(u)
    return out


def _spread(values: Sequence[float]) -> tuple[float, float]:
    v = [x for x in values if math.isfinite(x)]
    return (min(v), max(v)) if v else (math.nan, math.nan)


def _residual_table(
    prob: _Problem, nom_runs, fit_runs, holdout, cal_runs=None, spread_runs=()
) -> pd.DataFrame:
    """One row per datum: measured, the model at nominal, at the fit's estimates and at the
    calibrated study's values (``model_calibrated``; ``model_low``/``model_high``: its range
    across the undetermined parameters' intervals, NaN when all are determined)."""
    cal_runs = fit_runs if cal_runs is None else cal_runs
    rows = []
    for i, (name, nr, fr, cr) in enumerate(zip(prob.names, nom_runs, fit_runs, cal_runs)):
        mets, hists = prob.per_test[name]
        spread = [sr[i] for sr in spread_runs]
        k = 0
        for md in mets:
            lo, hi = _spread([float(sr["model"][k]) for sr in spread])
            rows.append(
                {
                    "test": name,
                    "kind": "metric",
                    "quantity": md.metric,
                    "t_ms": math.nan,
                    "measured": md.value,
                    "uncertainty": md.uncertainty,
                    "model_nominal": nr["model"][k],
                    "model_fit": fr["model"][k],
                    "residual_nominal": nr["residuals"][k],
                    "residual_fit": fr["residuals"][k],
                    "model_calibrated": cr["model"][k],
                    "residual_calibrated": cr["residuals"][k],
                    "model_low": lo,
                    "model_high": hi,
                    "holdout": name in holdout,
                    "where": md.where,
                }
            )
            k += 1
        for hd in hists:
            n = len(hd)
            lo, hi = _spread([float(np.sqrt(np.mean(sr["residuals"][k : k + n] ** 2))) for sr in spread])
            rows.append(
                {
                    "test": name,
                    "kind": "history",
                    "quantity": hd.signal,
                    "t_ms": math.nan,
                    "measured": math.nan,
                    "uncertainty": hd.uncertainty,
                    "model_nominal": math.nan,
                    "model_fit": math.nan,
                    "residual_nominal": float(np.sqrt(np.mean(nr["residuals"][k : k + n] ** 2))),
                    "residual_fit": float(np.sqrt(np.mean(fr["residuals"][k : k + n] ** 2))),
                    "model_calibrated": math.nan,
                    "residual_calibrated": float(np.sqrt(np.mean(cr["residuals"][k : k + n] ** 2))),
                    "model_low": lo,
                    "model_high": hi,
                    "holdout": name in holdout,
                    "where": hd.where,
                    "n_samples": n,
                }
            )
            k += n
    df = pd.DataFrame(rows)
    if "n_samples" not in df:
        df["n_samples"] = 1
    df["n_samples"] = df["n_samples"].fillna(1).astype(int)
    return df


def _holdout_summary(resid: pd.DataFrame, holdout, spread: bool = False) -> dict:
    """The hold-out tests' prediction by the calibrated study (the values it contains), with
    its range across the undetermined parameters' intervals when there are any (``spread``)."""
    if not holdout:
        return {}
    h = resid[resid["holdout"]]
    w = h["n_samples"].to_numpy(dtype=float)

    def rms(col):
        r = h[col].to_numpy(dtype=float)
        return float(np.sqrt(np.sum(w * r**2) / w.sum())) if w.size else math.nan

    lines = []
    for _, r in h.iterrows():
        rng = (
            f"; {r['model_low']:.4g} to {r['model_high']:.4g} across the undetermined"
            if spread and math.isfinite(r["model_low"])
            else ""
        )
        if r["kind"] == "metric":
            lines.append(
                f"{r['quantity']} at {r['test']}: measured {r['measured']:.4g} +- {r['uncertainty']:.2g}, "
                f"nominal {r['model_nominal']:.4g} ({r['residual_nominal']:+.1f} sd), calibrated study "
                f"{r['model_calibrated']:.4g} ({r['residual_calibrated']:+.1f} sd){rng}"
            )
        else:
            rng = (
                f"; {r['model_low']:.2f} to {r['model_high']:.2f} sd across the undetermined"
                if spread and math.isfinite(r["model_low"])
                else ""
            )
            lines.append(
                f"{r['quantity']} history at {r['test']}: rms {r['residual_nominal']:.2f} sd at nominal, "
                f"{r['residual_calibrated']:.2f} sd with the calibrated study{rng}"
            )
    return {
        "rms_nominal": rms("residual_nominal"),
        "rms_fit": rms("residual_fit"),
        "rms_calibrated": rms("residual_calibrated"),
        "lines": lines,
    }


def _misfit(chi2_fit: float, m: int, p: int, resid: pd.DataFrame) -> dict:
    """{} when the fit matches its data within their uncertainty; else what says it does not:
    chi^2 above the MISFIT_PERCENTILE point of chi^2 with m - p degrees of freedom and the reduced
    chi^2 above MISFIT_REDUCED. ``worst``: the three fitted data with the largest |residual|."""
    dof = m - p
    if dof <= 0:
        return {}
    red = chi2_fit / dof
    if red <= MISFIT_REDUCED or chi2_fit <= chi2_dist.ppf(MISFIT_PERCENTILE, dof):
        return {}
    f = resid[~resid["holdout"]].copy()
    f["abs"] = f["residual_fit"].abs()
    worst = [
        {"test": r["test"], "quantity": r["quantity"], "residual_fit": float(r["residual_fit"])}
        for _, r in f.sort_values("abs", ascending=False).head(3).iterrows()
    ]
    which = ", ".join(
        f"{w['quantity']}{' history' if w['quantity'] in _FRAME else ''} at {w['test']} ({w['residual_fit']:+.1f} sd)"
        for w in worst
    )
    return {
        "reduced_chi2": float(red),
        "dof": int(dof),
        "p_value": float(chi2_dist.sf(chi2_fit, dof)),
        "worst": worst,
        "sentence": (
            f"misfit: reduced chi^2 {red:.3g} on {dof} degrees of freedom (p = {chi2_dist.sf(chi2_fit, dof):.1e}): "
            f"the model cannot match these data within their uncertainty with any value of the fitted "
            f"parameters, so the intervals above are those of a misfit, not a measurement of them; the data "
            f"that disagree most: {which}; fit other parameters, or check these data"
        ),
    }


def _consequences(
    names, nom_runs, fit_runs, requirements: Mapping[str, float], cal_runs=None, spread_runs=()
):
    """Per test: null leakage after the test, hold ripple and the remnant check, nominal, at the
    fit's estimates and with the calibrated study's values (``_calibrated``; ``_low``/``_high``:
    their range across the undetermined parameters, NaN when all are determined); warnings where
    the calibrated study breaks what the nominal one met."""
    rows, warns = [], []
    q_max = requirements.get("q_null_lpm")
    ripple_max = requirements.get("hold_ripple_um")
    cal_runs = fit_runs if cal_runs is None else cal_runs
    for i, (name, nr, fit_run, fr) in enumerate(zip(names, nom_runs, fit_runs, cal_runs)):
        row = {"test": name}
        for tag, run in (("nominal", nr), ("fit", fit_run), ("calibrated", fr)):
            met = run["metrics"]
            rem = run["remnant"] or {}
            row[f"q_null_lpm_{tag}"] = met.get("q_null_lpm", math.nan)
            row[f"hold_ripple_um_{tag}"] = met.get("hold_ripple_um", math.nan)
            row[f"remnant_force_N_{tag}"] = rem.get("remnant_force_N", math.nan)
            row[f"failsafe_margin_N_{tag}"] = rem.get("failsafe_margin_N", math.nan)
            row[f"lifts_at_null_{tag}"] = rem.get("lifts")
            row[f"success_{tag}"] = run["success"]
        for key in ("q_null_lpm", "hold_ripple_um"):
            lo, hi = _spread([float(sr[i]["metrics"].get(key, math.nan)) for sr in spread_runs])
            row[f"{key}_low"], row[f"{key}_high"] = lo, hi
        rows.append(row)
        if not fr["success"]:
            warns.append(f"{name}: the full model fails with the calibrated study's values ({fr['message']})")
            continue

        def rng(key, fmt):
            lo, hi = row[f"{key}_low"], row[f"{key}_high"]
            return (
                f"; {lo:{fmt}} to {hi:{fmt}} across the undetermined parameters" if math.isfinite(lo) else ""
            )

        if row["lifts_at_null_calibrated"]:
            warns.append(
                f"{name}: with the calibrated hysteresis the remnant opening force after the test, "
                f"{row['remnant_force_N_calibrated']:.2f} N, exceeds the fail-safe margin at null "
                f"{row['failsafe_margin_N_calibrated']:.2f} N: the valve lifts off its seat at null "
                f"(null leakage {row['q_null_lpm_calibrated']:.3g} L/min per valve, "
                f"{row['q_null_lpm_nominal']:.3g} at nominal)"
            )
        q = row["q_null_lpm_calibrated"]
        if q_max is not None and math.isfinite(q) and q > q_max:
            warns.append(
                f"{name}: with the calibrated study the null leakage after the test is {q:.3g} L/min per "
                f"valve, above the requirement {q_max:g} L/min ({row['q_null_lpm_nominal']:.3g} at nominal"
                f"{rng('q_null_lpm', '.3g')})"
            )
        rp = row["hold_ripple_um_calibrated"]
        if ripple_max is not None and math.isfinite(rp) and rp > ripple_max:
            warns.append(
                f"{name}: with the calibrated study the hold ripple is {rp:.3g} um peak to peak, above the "
                f"requirement {ripple_max:g} um ({row['hold_ripple_um_nominal']:.3g} at nominal"
                f"{rng('hold_ripple_um', '.3g')})"
            )
    return pd.DataFrame(rows), warns


def calibrated_study(study, values: Mapping[str, float], unknowns: Sequence[Unknown]):
    """``study`` with the fitted ``values`` [SI] written into its sections (the field each
    Unknown names) and ``_calibrated`` appended to its name."""
    by_name = {u.name: u for u in unknowns}
    per_section: dict[str, dict] = {}
    for name, v in values.items():
        u = by_name[name]
        per_section.setdefault(u.section, {})[u.attribute] = float(v)
    kw = {sec: dataclasses.replace(getattr(study, sec), **vals) for sec, vals in per_section.items()}
    info = getattr(study, "info", None)
    if info is not None and hasattr(info, "name"):
        kw["info"] = dataclasses.replace(info, name=f"{info.name}_calibrated")
    return study.replace(**kw)


def synthetic_data(
    system,
    tests: Mapping[str, object],
    wanted: Sequence[tuple[str, str, float]],
    values: Mapping[str, float],
    *,
    seed: int = 0,
    unknowns=DEFAULT_UNKNOWNS,
) -> tuple[MetricDatum, ...]:
    """What a rig would measure if the model were true at ``values`` [SI] of the unknowns: each
    ``(test, metric, uncertainty)`` of ``wanted`` as the model's value plus seeded Gaussian noise
    of that standard uncertainty. For planning a calibration (will these tests determine the
    parameters?) and for testing one on data whose truth is known."""
    rng = np.random.default_rng(seed)
    sysv = apply_unknowns(system, values, unknowns)
    runs = {name: simulate(sysv, tests[name]) for name in dict.fromkeys(t for t, _m, _u in wanted)}
    out = []
    for test, metric, u in wanted:
        res = runs[test]
        if not res.success:
            raise ValueError(f"synthetic_data: the simulation of {test} failed ({res.message})")
        out.append(
            MetricDatum(
                test,
                metric,
                float(res.metrics[metric]) + float(rng.normal()) * u,
                float(u),
                where=f"synthetic {test}",
            )
        )
    return tuple(out)


def measured_system(study, design: Mapping):
    """The full model (its system only) of the measured design ``{"A_r0", "d" [SI], "bender" name, "x0": [m], a rule
    name or None}`` in ``study`` (:func:`explorer.analysis.designs.full_model.design_system`)."""
    return _design_system(study, {k: design.get(k) for k in ("A_r0", "d", "bender", "x0")})[2]


def consequence_bounds(study) -> dict:
    """The tightest upper bounds the study's requirements (defaults included) put on the null
    leakage per valve [L/min] and the hold ripple [um]: what a fit is re-checked against."""
    out = {}
    for r in study_requirements(study):
        if r.metric in ("q_null_lpm", "hold_ripple_um") and r.max is not None:
            out[r.metric] = min(out.get(r.metric, math.inf), r.max)
    return out


def calibrate(
    study,
    data,
    *,
    params: Sequence[str] | None = None,
    holdout: Sequence[str] | None = None,
    jobs: int = 1,
    mapper: Callable | None = None,
    **kw,
) -> CalibrationResult:
    """Fit the open parameters of ``study``'s full model to measured ``data``.

    data: a calibration file's path or a parsed :class:`~explorer.inputs.calibration_file.CalibrationSpec`
    (see :mod:`explorer.inputs.calibration_file`); params: names of the parameters to fit (default: the file's
    ``[fit] parameters``); holdout: tests left out of the fit and predicted (default: the file's);
    jobs: processes for the simulations. Other keywords go to :func:`fit` (``starts``, ``seed``,
    ``profile``...; default: the file's). Returns a :class:`CalibrationResult` with
    ``.parameters`` (estimate and interval), ``.residuals``, ``.study`` (calibrated) and the rest.
    """
    spec = data if isinstance(data, CalibrationSpec) else load_calibration(data, study, params=params)
    chosen = spec.parameters
    if params is not None:
        by_name = {u.name: u for u in spec.parameters}
        pool = {u.name: u for u in study_unknowns(study)}
        missing = [n for n in params if n not in by_name and n not in pool]
        if missing:
            raise StudyError(f"params: unknown parameter {missing[0]!r}; allowed: {', '.join(pool)}")
        chosen = tuple(by_name.get(n) or pool[n] for n in params)
    system = measured_system(study, spec.design)
    settings = {
        "starts": spec.starts,
        "seed": spec.seed,
        "diff_step": spec.diff_step,
        "max_nfev": spec.max_nfev,
        "profile": spec.profile,
    }
    settings.update(kw)
    return fit(
        system,
        spec.data,
        chosen,
        holdout=spec.holdout if holdout is None else tuple(holdout),
        mapper=mapper or pool_mapper(jobs),
        requirements=consequence_bounds(study),
        study=study,
        **settings,
    )
