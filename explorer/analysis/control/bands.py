"""The band every full-model metric has over the parameters the paper leaves open
(``explorer.sensitivity(study, design)`` is the API over it).

For one design (a :class:`~explorer.physics.transient.system.TransientSystem`) and its tests, the
tests run at the nominal point and at a small scrambled Sobol sample of the unknowns
(:mod:`explorer.physics.unknowns`, each sampled uniformly in its own scale, lin or log), seeded so
the sample is the same on every run. For each test and metric the result gives

* ``nominal``: the value at the system as it stands;
* ``min``, ``max``: the band over the sample and the nominal point;
* ``driver``: the unknown whose value is most strongly rank-correlated with the metric over
  the sample (Spearman's rho, :func:`scipy.stats.spearmanr`), and ``rho``, that correlation;
  none (``""``, rho NaN) when the metric does not move: a band narrower than a relative 1e-6
  of the metric's magnitude or than the absolute floor of its unit (:data:`WIDTH_FLOOR`),
  where a rank correlation would rank the solver's last digits (a null leakage constant to
  1e-6 L/min is not "driven" by anything);
* a metric that is NaN at some point where others are finite (a rise, settling or fall time:
  never reached, never settled) has an open band: ``max`` is NaN, like the metric itself
  (``min`` is the best finite value), so that the band's worst case fails a bound on it.

A rank correlation on 16 points is a screening, not a variance decomposition: it names the
unknown that moves a metric monotonically the most, and is reliable for the strong ones
(|rho| > 0.5); SALib's Sobol indices would need a few hundred runs per design. The band
itself does not depend on that choice. A run that fails counts as NaN for every metric and
is reported in ``n_failed``.

The cost is ``(n + 1) * len(tests)`` simulations per design (16 + 1 points: 102 for the
paper's six tests). :func:`band_runs` lists them, so a parallel executor can run them with
the confirmation's other simulations; :func:`band_from_runs` assembles the result, the
same whatever the order they ran in.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from explorer.physics.transient import model as M
from explorer.physics.transient.system import TransientSystem, simulate
from explorer.physics.unknowns import DEFAULT_UNKNOWNS, Unknown, apply_unknowns, nominal_values

__all__ = [
    "SAMPLE_SIZE",
    "sample_unknowns",
    "band_runs",
    "band_from_runs",
    "sensitivity_system",
    "Band",
    "BandResult",
    "envelope",
    "width_floor",
    "WIDTH_FLOOR",
    "RELATIVE_WIDTH_FLOOR",
]

#: default number of sample points (a power of 2, as a Sobol sequence's balance needs)
SAMPLE_SIZE = 16

#: step-response columns kept for the band plot (SI names of the time history)
ENVELOPE_SAMPLES = 600

#: a band narrower than this fraction of the metric's magnitude does not move: no driver
RELATIVE_WIDTH_FLOOR = 1e-6

#: a band narrower than this, in the metric's display unit (its name's last part), does not
#: move either: far below any instrument and the model's own accuracy (1 us, 1 nm, 1e-5 L/min
#: = 10 mm^3/min, a six-thousandth of the 0.06 L/min null-leakage bound). A seated valve's null
#: leakage, fixed by the clearance and the pressures, spreads by about 1e-6 L/min over the
#: sample of the paper's design (0.029229-0.029230 L/min): the solver's last digits, which a
#: rank correlation would still attribute to an unknown with |rho| near 1.
WIDTH_FLOOR = {
    "ms": 1e-3,
    "pct": 1e-3,
    "um": 1e-3,
    "mm": 1e-6,
    "lpm": 1e-5,
    "mps": 1e-6,
    "bar": 1e-3,
    "Hz": 1e-3,
    "deg": 1e-3,
    "db": 1e-4,
}

#: metrics whose NaN means "never" (reached, settled, returned): their band is open
_TIME_METRICS = ("rise_time", "settling_time", "fall_time")


def sample_unknowns(
    unknowns: Sequence[Unknown] = DEFAULT_UNKNOWNS, n: int = SAMPLE_SIZE, seed: int = 0
) -> list[dict]:
    """``n`` points ``{name: value [SI]}`` of a scrambled Sobol sequence over the unknowns'
    ranges, each in its scale; deterministic for a given seed."""
    if n < 2 or n & (n - 1):
        raise ValueError(f"sample size n = {n}: a power of 2, at least 2 (a Sobol sequence's balance)")
    unknowns = tuple(unknowns)
    if not unknowns:
        return []
    from scipy.stats import (
        qmc,  # deferred: scipy.stats costs 0.4 s of import in every worker that runs a band
    )

    u = qmc.Sobol(len(unknowns), scramble=True, seed=seed).random(n)
    return [{k.name: k.from_unit(float(x)) for k, x in zip(unknowns, row)} for row in u]


def band_runs(
    system: TransientSystem,
    tests: Sequence[tuple[str, object]],
    unknowns: Sequence[Unknown] = DEFAULT_UNKNOWNS,
    n: int = SAMPLE_SIZE,
    seed: int = 0,
) -> list[tuple[int, str, TransientSystem, object]]:
    """The simulations of one band: ``(point, label, system, test)`` with point -1 the
    nominal and 0..n-1 the sample points, each test of ``tests`` (label, test) at each."""
    points = sample_unknowns(unknowns, n, seed)
    out = [(-1, label, system, test) for label, test in tests]
    for i, values in enumerate(points):
        sys_i = apply_unknowns(system, values, unknowns)
        out += [(i, label, sys_i, test) for label, test in tests]
    return out


@dataclass(frozen=True)
class Band:
    """One metric of one test over the unknowns: nominal, min, max, the strongest driver."""

    test: str
    metric: str
    nominal: float
    min: float
    max: float
    driver: str
    rho: float

    @property
    def relative_width(self) -> float:
        """(max - min)/|nominal|, NaN if the nominal is 0 or not finite."""
        if not (math.isfinite(self.nominal) and self.nominal != 0):
            return math.nan
        return (self.max - self.min) / abs(self.nominal)


@dataclass
class BandResult:
    """Bands of every numeric metric of every test (:class:`Band`), the sample, failures,
    the step-response envelopes and the number of simulations."""

    bands: list
    unknowns: tuple
    sample: list
    nominal_unknowns: dict
    n_failed: int
    n_simulations: int
    envelopes: dict = field(default_factory=dict, repr=False)

    def band(self, test: str, metric: str) -> Band:
        for b in self.bands:
            if b.test == test and b.metric == metric:
                return b
        raise KeyError(f"no band for {metric} at {test}")

    def to_frame(self):
        """pandas table: test, metric, nominal, min, max, driver, rho."""
        return pd.DataFrame(
            [b.__dict__ for b in self.bands],
            columns=["test", "metric", "nominal", "min", "max", "driver", "rho"],
        )


def _numeric(v) -> bool:
    return isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, (bool, np.bool_))


def envelope(t: np.ndarray, X: np.ndarray, n: int = ENVELOPE_SAMPLES) -> tuple[np.ndarray, np.ndarray]:
    """(t, X) resampled to ``n`` points (linear interpolation) for the band plot [SI]."""
    tt = np.linspace(float(t[0]), float(t[-1]), n)
    return tt, np.interp(tt, t, X)


def band_from_runs(
    records: dict,
    tests: Sequence[tuple[str, object]],
    unknowns: Sequence[Unknown],
    sample: list,
    nominal_unknowns: dict,
) -> BandResult:
    """Assemble a :class:`BandResult` from ``records[(point, label)] = {"success", "metrics",
    "X_envelope": (t, X) or None}`` (point -1 the nominal)."""
    unknowns = tuple(unknowns)
    bands = []
    n_failed = 0
    envelopes = {}
    ranked = (
        _centred_ranks(np.array([[p[u.name] for u in unknowns] for p in sample]))
        if sample and unknowns
        else None
    )
    for label, _test in tests:
        nom = records.get((-1, label), {})
        runs = [records.get((i, label), {}) for i in range(len(sample))]
        n_failed += sum(1 for r in [nom] + runs if not r.get("success"))
        names = [k for k, v in nom.get("metrics", {}).items() if _numeric(v)]
        seen = set(names)
        for r in runs:
            for k, v in r.get("metrics", {}).items():
                if k not in seen and _numeric(v):
                    names.append(k)
                    seen.add(k)
        nv = _values([nom], names, need_success=False)[0]  # the nominal: its values as recorded
        V = _values(runs, names)  # one row per sample point, NaN where a run failed or lacks it
        bands += _test_bands(label, names, nv, V, unknowns, sample, ranked)
        env = [
            r.get("X_envelope") for r in [nom] + runs if r.get("success") and r.get("X_envelope") is not None
        ]
        if env:
            t = env[0][0]
            Xs = np.array([e[1] for e in env])
            envelopes[label] = {
                "t": t,
                "nominal": nom["X_envelope"][1] if nom.get("X_envelope") is not None else Xs[0],
                "min": Xs.min(axis=0),
                "max": Xs.max(axis=0),
            }
    return BandResult(
        bands, unknowns, sample, nominal_unknowns, n_failed, (len(sample) + 1) * len(tests), envelopes
    )


def _values(runs: list, names: list, need_success: bool = True) -> np.ndarray:
    """(len(runs), len(names)) values of each run's numeric metrics (NaN: not numeric, absent, or
    the run failed when ``need_success``)."""
    V = np.full((len(runs), len(names)), math.nan)
    for i, r in enumerate(runs):
        if need_success and not r.get("success"):
            continue
        m = r.get("metrics", {})
        V[i] = [float(m[k]) if _numeric(m.get(k)) else math.nan for k in names]
    return V


def _test_bands(label, names, nv, V, unknowns, sample, ranked) -> list:
    """The :class:`Band` of each metric ``names[j]`` of one test: nominal ``nv[j]``, the sample's
    values ``V[:, j]``. Every metric at once where the values allow: the same numbers as a loop
    over the metrics (min and max are exact, and so is every sum of Spearman's rho: ranks are
    multiples of 1/2; see :func:`_drivers`)."""
    allv = np.vstack([V, nv[None, :]])
    finite = np.isfinite(allv)
    any_fin = finite.any(axis=0)
    with np.errstate(invalid="ignore"):
        lo = np.where(any_fin, np.where(finite, allv, np.inf).min(axis=0), math.nan)
        hi = np.where(any_fin, np.where(finite, allv, -np.inf).max(axis=0), math.nan)
    open_ = np.isnan(allv).any(axis=0) & any_fin
    moving = [bool(any_fin[j]) and _moves(m, float(lo[j]), float(hi[j])) for j, m in enumerate(names)]
    drivers = _drivers(unknowns, sample, V, [j for j, mv in enumerate(moving) if mv], ranked)
    out = []
    for j, metric in enumerate(names):
        h = float(hi[j])
        if open_[j] and metric.startswith(_TIME_METRICS):
            # a NaN among finite values (never reached at some point): the band is open, its
            # worst case "never", NaN like the metric
            h = math.nan
        driver, rho = drivers.get(j, ("", math.nan))
        out.append(Band(label, metric, float(nv[j]), float(lo[j]), h, driver, rho))
    return out


def _drivers(unknowns, sample, V, cols, ranked) -> dict:
    """{j: :func:`_driver` of column j of ``V``} for the columns ``cols``: at once for the columns
    finite throughout (with ``ranked``), one by one for the others. Exact: the ranks are
    multiples of 1/2 and their centred sums and products of a sample this size are exact in
    floating point, whatever the order of the sums, so only the last division and square root
    round, as in :func:`_driver`."""
    out = {}
    if not cols:
        return out
    sub = V[:, cols]
    whole = np.isfinite(sub).all(axis=0) if ranked is not None else np.zeros(len(cols), dtype=bool)
    batch = [c for c, w in zip(cols, whole) if w]
    for c, w in zip(cols, whole):
        if not w:
            out[c] = _driver(unknowns, sample, V[:, c], ranked)
    if not batch:
        return out
    A = V[:, batch]
    flat = np.ptp(A, axis=0) == 0
    if A.shape[0] < 4:
        flat[:] = True
    R = _column_ranks(A)
    R = R - R.mean(axis=0)
    yy = (R * R).sum(axis=0)
    rr = (ranked * ranked).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = (R.T @ ranked) / np.sqrt(rr[None, :] * yy[:, None])
    names = [u.name for u in unknowns]
    for k, c in enumerate(batch):
        if flat[k]:
            out[c] = ("", math.nan)
            continue
        a = np.where(np.isfinite(rho[k]), np.abs(rho[k]), -1.0)
        i = int(np.argmax(a))  # the first of equal |rho|, as the loop over the unknowns
        out[c] = (names[i], float(rho[k, i])) if a[i] > 0 else ("", math.nan)
    return out


def _column_ranks(A: np.ndarray) -> np.ndarray:
    """Average ranks (from 0) of each column of ``A`` (finite), ties sharing the mean of their
    ranks: :func:`_ranks` of every column at once."""
    n = A.shape[0]
    order = np.argsort(A, axis=0, kind="stable")
    S = np.take_along_axis(A, order, axis=0)
    first = np.ones(S.shape, dtype=bool)
    first[1:] = S[1:] != S[:-1]
    last = np.ones(S.shape, dtype=bool)
    last[:-1] = first[1:]
    pos = np.broadcast_to(np.arange(n)[:, None], S.shape)
    start = np.maximum.accumulate(np.where(first, pos, 0), axis=0)
    end = np.minimum.accumulate(np.where(last, pos, n)[::-1], axis=0)[::-1]
    R = np.empty(S.shape)
    np.put_along_axis(R, order, (start + end) / 2.0, axis=0)
    return R


def width_floor(metric: str) -> float:
    """The absolute width below which a band of ``metric`` does not move (its display unit's
    entry of :data:`WIDTH_FLOOR`; 0 for a metric without a unit there)."""
    base = metric
    for suffix in ("_first", "_worst"):
        if base.endswith(suffix):
            base = base[: -len(suffix)]
    return WIDTH_FLOOR.get(base.rsplit("_", 1)[-1], 0.0)


def _moves(metric: str, lo: float, hi: float) -> bool:
    """Whether a band [lo, hi] of ``metric`` is wider than numerical noise."""
    width = hi - lo
    return width > max(RELATIVE_WIDTH_FLOOR * max(abs(lo), abs(hi)), width_floor(metric))


def _ranks(a: np.ndarray) -> np.ndarray:
    """Average ranks of ``a`` (ties share the mean of their ranks), as scipy.stats.rankdata."""
    _u, inv, counts = np.unique(a, return_inverse=True, return_counts=True)
    ends = np.cumsum(counts)
    return ((ends - counts + ends - 1) / 2.0)[inv]


def spearman_rho(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation of ``x`` and ``y``: Pearson's of their average ranks (the
    definition scipy.stats.spearmanr uses, without its per-call overhead: the bands of a run
    ask for thousands)."""
    rx, ry = _ranks(np.asarray(x, dtype=float)), _ranks(np.asarray(y, dtype=float))
    rx, ry = rx - rx.mean(), ry - ry.mean()
    den = math.sqrt(float(rx @ rx) * float(ry @ ry))
    return float(rx @ ry) / den if den > 0 else math.nan


def _driver(unknowns, sample, vals, ranked=None) -> tuple[str, float]:
    """The unknown with the largest |Spearman rho| against ``vals`` over the sample.
    ``ranked``: the centred ranks of each unknown over the whole sample (:func:`_centred_ranks`,
    shape (len(sample), len(unknowns))), reused when every value is finite."""
    ok = np.isfinite(vals)
    if ok.sum() < 4 or np.ptp(vals[ok]) == 0:
        return "", math.nan
    if ranked is None or not ok.all():
        ranked = _centred_ranks(np.array([[p[u.name] for u in unknowns] for p in sample])[ok])
    ry = _ranks(vals[ok])
    ry = ry - ry.mean()
    den = np.sqrt((ranked * ranked).sum(axis=0) * float(ry @ ry))
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = (ry @ ranked) / den
    best, best_rho = "", 0.0
    for u, r in zip(unknowns, rho):  # the first of equal |rho|, as a loop over the unknowns
        if math.isfinite(r) and abs(r) > abs(best_rho):
            best, best_rho = u.name, float(r)
    return best, (best_rho if best else math.nan)


def _centred_ranks(X: np.ndarray) -> np.ndarray:
    """Average ranks of each column of ``X`` minus their mean (the columns of Spearman's rho)."""
    R = np.column_stack([_ranks(X[:, j]) for j in range(X.shape[1])]) if X.size else np.zeros(X.shape)
    return R - R.mean(axis=0)


def run_record(system: TransientSystem, test) -> dict:
    """One run of a band: success, metrics and the X(t) envelope of a step test."""
    res = simulate(system, test)
    rec = {
        "success": bool(res.success),
        "metrics": dict(res.metrics) if res.success else {},
        "X_envelope": None,
    }
    if res.success:
        rec["X_envelope"] = envelope(res.t, res.Y[:, M.IX])
    return rec


def sensitivity_system(
    system: TransientSystem,
    tests: Sequence[tuple[str, object]],
    unknowns: Sequence[Unknown] = DEFAULT_UNKNOWNS,
    n: int = SAMPLE_SIZE,
    seed: int = 0,
    map_fn=map,
) -> BandResult:
    """Bands of every metric of ``tests`` (label, test) on ``system`` over ``unknowns``:
    the nominal point and ``n`` Sobol points (seed ``seed``). ``map_fn`` runs the
    simulations (``map``, or a parallel executor's map; same result)."""
    unknowns = tuple(unknowns)
    runs = band_runs(system, tests, unknowns, n, seed)
    recs = list(map_fn(_run_tuple, [(s, t) for _i, _l, s, t in runs]))
    records = {(i, lab): rec for (i, lab, _s, _t), rec in zip(runs, recs)}
    return band_from_runs(
        records, tests, unknowns, sample_unknowns(unknowns, n, seed), nominal_values(system, unknowns)
    )


def _run_tuple(args) -> dict:
    return run_record(*args)
