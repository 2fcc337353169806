"""Per-design tuning of the PID of eq (25): K_p, K_I, K_D and the derivative filter N.

The paper found its gains "through a trial and error approach" for its own stage; a design
with another nozzle, bender or main stage has another loop gain, so comparing designs with
one fixed controller compares the controller's fit. :func:`tune` gives each design its own
gains on the full model (:func:`explorer.physics.transient.system.simulate`), against the study's
step tests and requirements:

    minimise   worst-case rise time over the study's steps and their repeats  [ms]
               (``rise_time_ms_worst``: the virgin first step is often the slowest)
    subject to every requirement on a step metric (overshoot, settling, hold ripple,
               steady-state error, null leakage, rise time, ...)

as a penalty: a candidate that meets every step requirement scores its worst rise time; one
that does not scores ``INFEASIBLE_OFFSET`` plus the sum of its relative violations, so any
feasible candidate beats any infeasible one and, among infeasible ones, the search moves
towards feasibility. A metric that is NaN (never settled) counts as a violation graded by how
far the hold ended from the set point, so the search can climb out of it.

A step whose set point is never reached on ANY repeat (``rise_time_ms``, ``_first`` or
``_worst`` NaN: the plain metric is the last repeat's, and a loop can reach its set point on
the last repeat only because the earlier ones left the hysteresis and the integrator primed)
is infeasible, whatever the requirements say, and is penalised as if its rise time were the
hold time stretched by the fraction of the step still missing at its end
(:func:`unreached_penalty`): always more than any finite rise time of the same step, so the
search can never trade a slow rise for a set point never reached, and still graded so that it
climbs towards the set point. ``missed`` names the repeat (``rise_time_ms_first_at_0.3mm =
NaN (set point never reached on the first, virgin repeat)``).

The search runs against the requirements tightened by ``margin`` (default 0.1: each bound
moved inside by 10 % of its value, :func:`tighten`; ``overshoot_pct <= 10`` is tuned as
``<= 9``): the gains are set on a real amplifier to a few per cent, and the parameters the
paper leaves open (:mod:`explorer.physics.unknowns`) move the overshoot and the settling by more, so a
controller tuned onto a bound (the paper design's 0.5 mm step at 10.1 % overshoot against 10 %,
flipped by 0.4 % on K_D) is a controller that fails on the bench. The best gains are then
checked against the requirements as written: ``feasible`` and ``missed`` are theirs, and
``margin_met`` / ``margin_missed`` say whether the margin held. When no candidate meets the
tightened requirements, a candidate that meets the written ones is preferred (the one closest
to the tightened ones) over one that meets neither.

The search, in the logarithms of the four gains (each spans one to three decades), spends
``max_simulations`` full-model step tests (default 300): first a scan of ``scan`` candidates
(the study's own gains and the points of a scrambled, seeded Sobol sequence over the bounds),
evaluated as one batch (a parallel ``map`` gives the same result as the serial one, bit for
bit); then scipy's bounded Nelder-Mead simplex (:func:`scipy.optimize.minimize`) from the
best of them in turn with the rest of the budget. A simplex candidate runs its tests in
order and stops as soon as its partial score (a lower bound: every violation only adds) cannot
beat the best one, so an infeasible candidate usually costs one or two tests, not all. A simplex needs no gradient, which matters here:
the objective is piecewise (the dead band of the pre-compression makes the rise time jump,
NaN metrics switch penalties on and off). Everything is deterministic for a given seed.

Physics that shapes the search: the pre-compression x0 holds each valve shut until the
bender force K_dv (V_amp - n) exceeds k_rb x0 minus the pressure force, a dead band of about
8 V at the valve (0.4 V at the controller with K_a = 20) that the P term alone crosses only
at about 50 um of error with K_p = 9 V/mm; the integrator or a larger K_p must carry the
small steps through it. The derivative filter acts on that crossing too: with the paper's
gains the 0.3 mm rise time is 3.2 ms at N = 1500 1/s and 10.7 ms at N = 2000 1/s (a cliff,
K_D N then no longer adds to the proportional action that opens the valve), so N is tuned
with the gains rather than fixed.

References
----------
.. [1] P. Tamburrano et al., Energies 13(9) 2267, 2020. doi:10.3390/en13092267
.. [2] J. A. Nelder, R. Mead, "A simplex method for function minimization", Comput. J. 7,
   308-313, 1965 (scipy's implementation, with bounds by clipping).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

from explorer.inputs.study.tuning import Tuning
from explorer.physics.transient.benches import StepTest
from explorer.physics.transient.model_params import STRUCTURES as _STRUCTURES
from explorer.physics.transient.system import TransientSystem, simulate

__all__ = [
    "GAINS",
    "TuningSpec",
    "TuningResult",
    "tune_system",
    "evaluate_gains",
    "score_metrics",
    "INFEASIBLE_OFFSET",
    "with_gains",
    "step_tests",
    "scan_points",
    "tighten",
    "unreached_penalty",
    "DEFAULT_MARGIN",
]

#: the tuned controller fields, in the order of a gain vector (SI: V/m, V/(m s), V s/m, 1/s)
GAINS = ("K_p", "K_I", "K_D", "filter_coefficient")

#: anti-windup options of the controller (explorer.physics.transient.model_params.Controller.anti_windup)
ANTI_WINDUP = ("none", "clamping")

#: controller structures the tuning may pick (explorer.physics.transient.model_params.Controller.structure)
STRUCTURES = _STRUCTURES

#: score offset of a candidate that misses a requirement [ms]: larger than any rise time
INFEASIBLE_OFFSET = 1000.0

#: the defaults of a tuning are those of the study's ``[tuning]`` section (one place for each value)
_STUDY_DEFAULTS = Tuning()

#: default margin of the tuning: each requirement's bound moved inside by this fraction of its
#: value while searching (gains are set on an amplifier to a few %, the unknowns move the
#: overshoot and the settling by more)
DEFAULT_MARGIN = _STUDY_DEFAULTS.margin

#: the rise time and its repeat variants: (suffix, which repeat, for the missed text)
RISE = "rise_time_ms"
_RISE_REPEATS = (
    ("", "the last repeat"),
    ("_first", "the first, virgin repeat"),
    ("_worst", "a middle repeat"),
)


@dataclass(frozen=True)
class TuningSpec:
    """How a design's PID is tuned (SI; the study's ``[tuning]`` keys).

    Bounds are (low, high) of each gain, searched in the logarithm. Defaults bracket the
    paper's gains (9 V/mm, 450 V/(mm s), 0.012 V s/mm, N = 7500 1/s) by about a decade each
    way: K_p 1-100 V/mm (1 mm of error then gives 1-100 V against the 5 V saturation),
    K_I 20-20 000 V/(mm s) (integral time K_p/K_I from 0.05 ms to 5 s), K_D 0.5-100 V s/m
    (derivative time 0.005-100 ms) and N 300-30 000 1/s (a filter from below the loop's
    crossover, ~500 rad/s, to well above the amplifier, 1400 rad/s).

    anti_windup: the integrator anti-windup options searched (``[controller].anti_windup``
    choices): the scan runs for each and the simplex continues from the best. Both by
    default: with "none" (Simulink's default, the paper prints none) an integral fast enough
    to pull the small steps through the dead band winds up during the rise and overshoots;
    "clamping" stops it integrating while the output saturates and lets K_I be larger.
    max_simulations: full-model step tests the search may spend (a candidate costs one per
    step test); scan: candidates of the first, batch stage per anti-windup option (the
    study's gains and scan - 1 Sobol points); seed: of the Sobol points; repeats: repeats
    of each step test while tuning (None, the default: the study's, so that the tuning sees
    the metrics the confirmation checks; 2 instead of 3 saves a third of the cost, but the
    small steps' last-repeat metrics still move: the paper's 0.3 mm rise time is 5.8 ms after
    2 repeats and 5.4 ms after 3). margin: the fraction of each requirement's bound the
    search keeps clear of (:func:`tighten`; 0 tunes onto the bounds as written), in [0, 1).
    structures: the controller structures searched with the gains (``[controller].structure``
    choices, :meth:`options`): with more than the study's own one, the scan's candidates (as
    many as the anti-windup options alone would get, 2 x 12) are spread over the (structure,
    anti-windup) options, every option starting from the same points, and the simplex
    continues from the best candidates whatever their structure; the budget is the same.
    every_repeat (default True): a step requirement holds only if it holds on the worst repeat
    (``<metric>_worst``: the paper design's 0.3 mm step settles on its last repeat but not on
    its first, virgin one).
    """

    K_p: tuple[float, float] = _STUDY_DEFAULTS.K_p
    K_I: tuple[float, float] = _STUDY_DEFAULTS.K_I
    K_D: tuple[float, float] = _STUDY_DEFAULTS.K_D
    filter_coefficient: tuple[float, float] = _STUDY_DEFAULTS.filter_coefficient
    anti_windup: tuple[str, ...] = _STUDY_DEFAULTS.anti_windup
    structures: tuple[str, ...] = _STUDY_DEFAULTS.structures
    max_simulations: int = _STUDY_DEFAULTS.max_simulations
    scan: int = _STUDY_DEFAULTS.scan
    seed: int = _STUDY_DEFAULTS.seed
    repeats: int | None = _STUDY_DEFAULTS.repeats
    margin: float = DEFAULT_MARGIN
    every_repeat: bool = _STUDY_DEFAULTS.every_repeat

    def __post_init__(self):
        for name in GAINS:
            lo, hi = getattr(self, name)
            if not (0 < lo < hi and math.isfinite(hi)):
                raise ValueError(f"tuning bounds of {name}: need 0 < low < high, got ({lo}, {hi})")
        if self.scan < 1:
            raise ValueError(f"tuning scan = {self.scan}: must be >= 1")
        if self.max_simulations < 1:
            raise ValueError(f"tuning max_simulations = {self.max_simulations}: must be >= 1")
        if self.repeats is not None and self.repeats < 1:
            raise ValueError(f"tuning repeats = {self.repeats}: must be >= 1 (or None: the study's)")
        if not (
            isinstance(self.margin, (int, float))
            and not isinstance(self.margin, bool)
            and 0.0 <= self.margin < 1.0
        ):
            raise ValueError(f"tuning margin = {self.margin!r}: a fraction in [0, 1)")
        if not self.anti_windup or any(a not in ANTI_WINDUP for a in self.anti_windup):
            raise ValueError(f"tuning anti_windup = {self.anti_windup!r}: choose from {ANTI_WINDUP}")
        if not self.structures or any(a not in STRUCTURES for a in self.structures):
            raise ValueError(f"tuning structures = {self.structures!r}: choose from {STRUCTURES}")

    def options(self) -> list[tuple[str, str]]:
        """The (structure, anti_windup) pairs searched: each structure with each anti-windup
        option, except that a structure with conditional integration ('+ci', which clamps the
        integrator itself and ignores anti_windup) is searched once, as "clamping"."""
        out = []
        for st in self.structures:
            if "ci" in st.split("+")[1:]:
                out.append((st, "clamping"))
            else:
                out += [(st, a) for a in self.anti_windup]
        return out

    @property
    def log_bounds(self) -> list[tuple[float, float]]:
        return [(math.log(getattr(self, n)[0]), math.log(getattr(self, n)[1])) for n in GAINS]

    def budget(self, n_tests: int) -> int:
        """Candidates the search may evaluate with ``n_tests`` step tests each."""
        return max(self.max_simulations // max(n_tests, 1), 1)


@dataclass
class TuningResult:
    """Outcome of :func:`tune_system`.

    gains: best gains found {K_p, K_I, K_D, filter_coefficient} [SI]; anti_windup, structure:
    with which anti-windup option and controller structure; feasible: they meet every step requirement as written (and
    reach every set point on every repeat); score: their score against those (worst rise time
    [ms] if feasible); metrics: their step metrics per test label; missed: the requirements
    as written they miss (text, empty if feasible); margin: the spec's; margin_met /
    margin_missed / search_score: the same against the requirements tightened by the margin
    (what the search minimised); start_gains / start_anti_windup / start_score / start_missed:
    the study's own controller against the requirements as written;
    n_candidates, n_simulations: what the search cost.
    """

    gains: dict
    anti_windup: str
    feasible: bool
    score: float
    worst_rise_time_ms: float
    metrics: dict
    missed: list
    start_gains: dict
    start_anti_windup: str
    start_score: float
    start_worst_rise_time_ms: float
    start_missed: list
    n_candidates: int
    n_simulations: int
    margin: float = 0.0
    margin_met: bool = False
    margin_missed: list = dataclasses.field(default_factory=list)
    search_score: float = math.nan
    structure: str = "pid"
    start_structure: str = "pid"


def _gains_dict(vec) -> dict:
    return {n: float(v) for n, v in zip(GAINS, vec)}


def with_gains(system: TransientSystem, gains: dict) -> TransientSystem:
    """``system`` with the controller gains replaced (keys of :data:`GAINS`, SI)."""
    return system.with_(**{f"controller__{k}": float(v) for k, v in gains.items()})


def evaluate_gains(
    system: TransientSystem, gains: dict, tests: Sequence[tuple[str, StepTest]], map_fn: Callable = map
) -> dict:
    """``{label: metrics}`` of each step test on ``system`` with ``gains``; a failed run gives
    ``{}`` (every requirement on it then fails). ``map_fn`` runs the tests (``map`` or a
    process pool's map: the same metrics)."""
    sysg = with_gains(system, gains)
    runs = list(map_fn(_metrics_of, [(sysg, test) for _label, test in tests]))
    return {label: m for (label, _t), m in zip(tests, runs)}


def _metrics_of(args) -> dict:
    system, test = args
    res = simulate(system, test)
    return dict(res.metrics) if res.success else {}


def _finite(v) -> bool:
    return isinstance(v, (int, float, np.floating)) and not isinstance(v, bool) and math.isfinite(v)


def _applies(req, label: str, metrics: dict) -> bool:
    """Whether ``req`` bounds a metric of the step test ``label`` (a failed run, with no
    metrics, is bound by every requirement on a step metric)."""
    if req.test is not None:
        return req.test == label
    return req.metric in metrics or (not metrics and _is_step_metric(req))


def _nan_grade(metrics: dict, test: StepTest) -> float:
    """How far a hold ended from its set point, in units of the 2 % band (>= 0): grades a
    NaN rise or settling time so that the search can climb towards the set point."""
    sse = metrics.get("steady_state_error_um")
    ripple = metrics.get("hold_ripple_um", 0.0)
    band = 0.02 * test.step * 1e6
    if not _finite(sse):
        return 10.0
    return (abs(sse) + 0.5 * (ripple if _finite(ripple) else 0.0)) / band


def _violation(req, value, metrics: dict, test: StepTest) -> float:
    """Relative violation (>= 0) of one requirement by one value."""
    if not _finite(value):
        return 1.0 + 0.1 * _nan_grade(metrics, test)
    v = 0.0
    if req.max is not None:
        scale = max(abs(req.max), 1e-9)
        if (value >= req.max) if req.strict else (value > req.max):
            v += (value - req.max) / scale + (1e-6 if req.strict else 0.0)
    if req.min is not None:
        scale = max(abs(req.min), 1e-9)
        if (value <= req.min) if req.strict else (value < req.min):
            v += (req.min - value) / scale + (1e-6 if req.strict else 0.0)
    return v


def _is_rise(req) -> bool:
    return req.metric in (RISE + suffix for suffix, _w in _RISE_REPEATS)


def _shortfall(metrics: dict, suffix: str, test: StepTest) -> float:
    """Fraction of the step still missing at the end of the hold of one repeat (the mean error
    over the steady window, ``steady_state_error_um<suffix>``), in [0, 1]; 1 without a value."""
    sse = metrics.get("steady_state_error_um" + suffix)
    if not _finite(sse):
        return 1.0
    return min(abs(float(sse)) / (test.step * 1e6), 1.0)


def unreached_penalty(metrics: dict, test: StepTest, rise_bound_ms: float | None) -> float:
    """Relative violation (> 0) of a step whose set point is never reached on some repeat, or 0
    if every repeat reaches it.

    The rise time of a repeat that never reaches 90 % of the step is taken as the hold time
    stretched by the fraction of the step still missing at its end (the largest over the
    unreached repeats), T = hold (1 + shortfall), and scored like a rise time against
    ``rise_bound_ms`` (the rise-time bound on this test, the hold without one), plus 1:
    ``1 + (T - bound)/bound``, which exceeds the violation ``(r - bound)/bound`` of any
    finite rise time r (r < hold), so never reaching cannot pay, and still falls as the hold
    ends nearer its set point."""
    nan = _unreached(metrics)
    if not nan:
        return 0.0
    hold_ms = test.hold_time * 1e3
    bound = rise_bound_ms if rise_bound_ms is not None and rise_bound_ms > 0 else hold_ms
    g = max(_shortfall(metrics, suffix, test) for suffix in nan)
    return 1.0 + max(hold_ms * (1.0 + g) - bound, 0.0) / bound


def _unreached(metrics: dict) -> list[str]:
    """Suffixes of the rise-time repeats that are NaN (all of them for a failed run)."""
    if not metrics:
        return [suffix for suffix, _w in _RISE_REPEATS]
    plain = metrics.get(RISE)
    return [suffix for suffix, _w in _RISE_REPEATS if not _finite(metrics.get(RISE + suffix, plain))]


def _value(metrics: dict, metric: str, every_repeat: bool):
    """The value a requirement on ``metric`` is scored against: with ``every_repeat`` the worst
    repeat's (``<metric>_worst``, the worst over the repeats in the metric's bad direction, the
    virgin first one included) where the step test reports one, else the plain (last repeat's)."""
    if every_repeat and not metric.endswith(("_worst", "_first")) and metric + "_worst" in metrics:
        return metrics[metric + "_worst"]
    return metrics.get(metric)


def score_metrics(
    metrics_by_label: dict, tests: Sequence[tuple[str, StepTest]], requirements, every_repeat: bool = False
) -> tuple:
    """(score, worst rise time [ms] over the steps and their repeats, missed requirement texts)
    of one candidate.

    ``requirements``: objects with ``metric``, ``test`` (label or None), ``max``, ``min``,
    ``strict``, ``text()``; those on metrics no step test reports (sine metrics) are left to
    the confirmation. A step whose set point is never reached on any repeat is infeasible
    (:func:`unreached_penalty`), with or without a rise-time requirement. ``every_repeat``: a
    requirement holds only if it holds on the worst repeat (:func:`_value`)."""
    total = 0.0
    missed = []
    rises = []
    for label, test in tests:
        m = metrics_by_label.get(label, {})
        # the worst repeat's (the virgin step's is often the slowest) where the step repeats
        r = m.get("rise_time_ms_worst", m.get("rise_time_ms"))
        rises.append(r if _finite(r) else math.nan)
        nan = _unreached(m)
        rise_bounds = []
        named = set()
        for req in requirements:
            if not _applies(req, label, m):
                continue
            if _is_rise(req) and req.max is not None:
                rise_bounds.append(req.max)
            value = _value(m, req.metric, every_repeat)
            if _is_rise(req) and not _finite(value):
                # scored once, below, as a set point never reached
                v = 1.0
                named.add(req.metric)
            else:
                v = _violation(req, value, m, test)
            if v > 0:
                if not (_is_rise(req) and not _finite(value)):
                    total += v
                shown = "NaN" if not _finite(value) else f"{value:.4g}"
                bound = req.bound() if hasattr(req, "bound") else req.text()
                name = req.metric
                if every_repeat and not name.endswith(("_worst", "_first")) and name + "_worst" in m:
                    name += "_worst"
                missed.append(f"{name}_at_{label} = {shown} fails {bound}")
        if nan:
            total += unreached_penalty(m, test, min(rise_bounds) if rise_bounds else None)
            listed = [sfx for sfx in nan if sfx != "_worst"] or ["_worst"]
            for sfx in listed:
                if RISE + sfx in named:
                    continue
                what = dict(_RISE_REPEATS)[sfx]
                missed.append(f"{RISE}{sfx}_at_{label} = NaN (set point never reached on {what})")
    worst = max(rises) if rises and all(math.isfinite(r) for r in rises) else math.nan
    if total == 0.0 and math.isfinite(worst):
        return worst, worst, missed
    return INFEASIBLE_OFFSET + 100.0 * total, worst, missed


def tighten(requirements, margin: float) -> tuple:
    """The requirements with each bound moved inside by ``margin`` times its magnitude (an
    upper bound b becomes b - margin |b|, a lower bound b + margin |b|; a bound of 0 stays; a
    range that would cross itself closes on its middle). Requirements that are not dataclasses
    are returned as they are when ``margin`` is 0."""
    if margin == 0:
        return tuple(requirements)
    out = []
    for req in requirements:
        hi = None if req.max is None else req.max - margin * abs(req.max)
        lo = None if req.min is None else req.min + margin * abs(req.min)
        if hi is not None and lo is not None and lo > hi:
            lo = hi = 0.5 * (req.min + req.max)
        out.append(dataclasses.replace(req, max=hi, min=lo))
    return tuple(out)


#: metrics only step tests report (and their _first / _worst variants)
_STEP_ONLY = (
    "rise_time_ms",
    "overshoot_pct",
    "settling_time_ms",
    "steady_state_error_um",
    "hold_ripple_um",
    "hunting",
    "q_null",
)


def _is_step_metric(req) -> bool:
    return req.metric.startswith(_STEP_ONLY)


def step_tests(tests: Iterable) -> list[tuple[str, StepTest]]:
    """The (label, StepTest) pairs of a list of (label, test)."""
    return [(lab, t) for lab, t in tests if isinstance(t, StepTest)]


class _Objective:
    """Picklable objective in log-gain space: (score, worst rise, missed, metrics)."""

    def __init__(self, system, tests, requirements, every_repeat=False):
        self.system = system
        self.tests = list(tests)
        self.requirements = tuple(requirements)
        self.every_repeat = every_repeat

    def __call__(self, z) -> tuple:
        gains = _gains_dict(np.exp(np.asarray(z, dtype=float)))
        metrics = evaluate_gains(self.system, gains, self.tests)
        return (*score_metrics(metrics, self.tests, self.requirements, self.every_repeat), metrics)

    def bounded(self, z, bound: float) -> tuple:
        """(score tuple, tests run): the tests in order, stopping once the partial score (a
        lower bound of the full one) reaches ``bound``."""
        sysg = with_gains(self.system, _gains_dict(np.exp(np.asarray(z, dtype=float))))
        metrics: dict = {}
        for k, (label, test) in enumerate(self.tests, start=1):
            metrics[label] = _metrics_of((sysg, test))
            out = score_metrics(metrics, self.tests[:k], self.requirements, self.every_repeat)
            if out[0] >= bound and k < len(self.tests):
                return (*out, metrics), k
        return (*out, metrics), len(self.tests)


def scan_points(spec: TuningSpec, start_gains: dict) -> np.ndarray:
    """The scan stage's candidates in log-gain space: the study's gains (clipped into the
    bounds) and ``spec.scan - 1`` scrambled Sobol points over the bounds (seed ``spec.seed``)."""
    lb = np.array([b[0] for b in spec.log_bounds])
    ub = np.array([b[1] for b in spec.log_bounds])
    z0 = np.clip(np.log([start_gains[n] for n in GAINS]), lb, ub)
    if spec.scan == 1:
        return z0[None, :]
    m = int(math.ceil(math.log2(spec.scan - 1))) if spec.scan > 2 else 0
    u = qmc.Sobol(len(GAINS), scramble=True, seed=spec.seed).random_base2(m)[: spec.scan - 1]
    return np.vstack([z0, lb + u * (ub - lb)])


def _initial_simplex(z: np.ndarray, spec: TuningSpec) -> np.ndarray:
    """A simplex at ``z``: a step of a factor 1.5 along each gain, towards the inside of the
    bounds."""
    lb = np.array([b[0] for b in spec.log_bounds])
    ub = np.array([b[1] for b in spec.log_bounds])
    h = math.log(1.5)
    pts = [z]
    for i in range(len(z)):
        p = z.copy()
        p[i] = z[i] + h if z[i] + h <= ub[i] else z[i] - h
        pts.append(np.clip(p, lb, ub))
    return np.array(pts)


def tune_system(
    system: TransientSystem,
    tests: Sequence[tuple[str, StepTest]],
    requirements=(),
    spec: TuningSpec | None = None,
    *,
    map_fn: Callable = map,
) -> TuningResult:
    """Tune K_p, K_I, K_D and N of ``system`` for its step ``tests`` (label, StepTest) under
    ``requirements`` (see :func:`score_metrics`); the search of the module docstring.

    ``map_fn`` evaluates the scan's batch of candidates (``map``, or a process pool's ``map``:
    the result is the same); the simplex runs here. Deterministic for a given spec (seed) and
    system.
    """
    spec = spec or TuningSpec()
    tests = step_tests(tests)
    if spec.repeats is not None:
        tests = [(lab, dataclasses.replace(t, repeats=spec.repeats)) for lab, t in tests]
    if not tests:
        raise ValueError("tuning needs at least one step test")
    loose = tuple(requirements)
    reqs = tighten(loose, spec.margin)  # what the search minimises against
    c = system.controller
    every = spec.every_repeat
    start = {n: float(getattr(c, n)) for n in GAINS}
    budget = spec.budget(len(tests))
    # the study's own controller is the first candidate; each searched option gets the scan
    Z = scan_points(spec, start)
    own = (c.structure, c.anti_windup)
    if tuple(spec.structures) == (c.structure,):
        # gains (and anti-windup) only: each anti-windup option gets the whole scan
        batch = [(own, Z[0])]
        batch += [
            ((c.structure, a), z) for a in spec.anti_windup for z in (Z[1:] if a == c.anti_windup else Z)
        ]
    else:
        # structures and gains: the scan's candidates (as many as the anti-windup options alone
        # would get) are spread over the (structure, anti-windup) options, each option with the
        # same leading points (the study's gains first), point by point so that a budget cut
        # drops points, not options
        opts = spec.options()
        k = max(2, math.ceil(len(Z) * len(spec.anti_windup) / len(opts)))
        batch = [(own, Z[0])]
        for j in range(min(k, len(Z))):
            batch += [(o, Z[j]) for o in opts if not (j == 0 and o == own)]
    batch = batch[:budget]
    options = list(dict.fromkeys(o for o, _z in batch))
    objectives = {
        o: _Objective(
            system.with_(controller__structure=o[0], controller__anti_windup=o[1]), tests, reqs, every
        )
        for o in options
    }
    evals = list(map_fn(_call, [(objectives[o], z) for o, z in batch]))
    n_eval = len(evals)
    order = sorted(range(n_eval), key=lambda i: (evals[i][0], i))
    best = [evals[order[0]][0], batch[order[0]][1], evals[order[0]], batch[order[0]][0]]
    start_eval = evals[0]
    # the best candidate that meets the requirements as written (by its tightened score), in
    # case none meets the tightened ones: [tightened score, z, evaluation, option]
    fallback: list = []

    def keep_fallback(out, z, aw):
        if out[0] < INFEASIBLE_OFFSET:
            return  # meets the tightened ones: ``best`` has it
        if score_metrics(out[3], tests, loose, every)[0] < INFEASIBLE_OFFSET and (
            not fallback or out[0] < fallback[0]
        ):
            fallback[:] = [out[0], np.array(z, dtype=float), out, aw]

    for k in order:
        keep_fallback(evals[k], batch[k][1], batch[k][0])

    n_sims = n_eval * len(tests)

    # the simplex from the best scan candidates in turn (its option fixed) while budget lasts;
    # a candidate's tests run in order and stop once its score cannot beat the best one (every
    # violation adds to the score, so a partial score is a lower bound of the full one)
    for i in order:
        if n_sims + len(tests) > spec.max_simulations:
            break
        aw, z0 = batch[i]
        objective = objectives[aw]

        def f(z, objective=objective, aw=aw):
            nonlocal n_eval, n_sims
            if n_sims + len(tests) > spec.max_simulations:
                raise _BudgetSpent
            n_eval += 1
            out, n_run = objective.bounded(z, best[0])
            n_sims += n_run
            if n_run == len(tests):
                keep_fallback(out, z, aw)
            if out[0] < best[0]:
                best[:] = [out[0], np.array(z, dtype=float), out, aw]
            return out[0]

        try:
            minimize(
                f,
                z0,
                method="Nelder-Mead",
                bounds=spec.log_bounds,
                options={
                    "maxfev": 100 * spec.max_simulations,
                    "initial_simplex": _initial_simplex(z0, spec),
                    "xatol": 1e-3,
                    "fatol": 1e-3,
                },
            )
        except _BudgetSpent:
            break
    if best[0] >= INFEASIBLE_OFFSET and fallback:
        best = fallback
    structure, aw = best[3]
    gains = _gains_dict(np.exp(best[1]))
    if np.array_equal(best[1], Z[0]) and np.array_equal(Z[0], np.log([start[n] for n in GAINS])):
        gains = dict(start)  # the study's own gains, exactly (not through log and exp)
    search_score, _w, margin_missed, metrics = best[2]
    # the verdict: the best gains against the requirements as written (same runs)
    score, worst, missed = score_metrics(metrics, tests, loose, every)
    s_score, s_worst, s_missed = score_metrics(start_eval[3], tests, loose, every)
    return TuningResult(
        gains=gains,
        anti_windup=aw,
        feasible=score < INFEASIBLE_OFFSET,
        score=score,
        worst_rise_time_ms=worst,
        metrics=metrics,
        missed=missed,
        start_gains=start,
        start_anti_windup=c.anti_windup,
        structure=structure,
        start_structure=c.structure,
        start_score=s_score,
        start_worst_rise_time_ms=s_worst,
        start_missed=s_missed,
        n_candidates=n_eval,
        n_simulations=n_sims,
        margin=float(spec.margin),
        margin_met=search_score < INFEASIBLE_OFFSET,
        margin_missed=margin_missed if search_score >= INFEASIBLE_OFFSET else [],
        search_score=search_score,
    )


def _call(args):
    objective, z = args
    return objective(z)


class _BudgetSpent(Exception):
    """The simulation budget is spent: ends the simplex."""
