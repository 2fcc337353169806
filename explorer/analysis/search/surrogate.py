"""The surrogate of the full model: the outcome of a design predicted from the design variables
and the simplified model's quantities, with its uncertainty.

Learned after each round of the search, on every design confirmed so far:

* **pass/fail**, as the worst margin of the design over the requirements in force
  (:mod:`explorer.analysis.search.outcomes`): a design passes exactly when that margin is >= 0. It
  is learned as a number, not as a class, because the search needs it most before any design
  passes (a classifier cannot be fitted on one class: the paper study's first confirmation
  had 0 of 7 passing), and a margin says how far a failure is from passing;
* **the margin of each requirement** that has failed on some design so far (one that has never
  failed gives no information its pass/fail model lacks).

The probability that a design meets every requirement lies between two bounds made of the
models' probabilities P_w = Φ(μ_w/σ_w) (the worst margin >= 0) and P_r = Φ(μ_r/σ_r):

* above, ``min(P_w, min_r P_r)``: "every requirement met" is contained in each "r met"
  (Fréchet's bound, true whatever the dependence between requirements);
* below, ``Π_r P_r``: requirements that move together, as the rise times of four steps do, are
  positively associated, and then P(all) >= the product (Harris–FKG).

The search uses their geometric mean, ``ln P = (ln upper + ln lower)/2``. The upper bound
alone ranks every design alike as soon as one requirement fails on every design so far (the
paper study's settling time with the paper's gains: never settled, on every design); the
lower bound alone counts correlated requirements many times. The mean keeps both: a design
predicted to fail fewer requirements, by less, ranks higher.

The models (``kind``):

* ``"gp"`` (default): scikit-learn's Gaussian process regression, a Matérn 5/2 kernel of one
  length scale over the standardised features, times a constant, plus a linear kernel (so that
  a trend seen in one corner of the design space is extrapolated into the unexplored ones,
  rather than every far design reverting to the mean) and a white-noise term (the full
  model's outcomes are deterministic, but a tuned controller makes them a rough function of
  the design); ``normalize_y``; the Matérn amplitude at least 0.1 of the margins' variance (so
  that far from the designs seen the prior's uncertainty returns even when every margin so
  far is alike) and the predictive sd at least 0.05. Chosen because the search learns from tens of designs, where a
  Gaussian process is the standard surrogate (Jones et al. 1998, "Efficient global optimization
  of expensive black-box functions"), and because its predictive standard deviation is what
  makes an unexplored region worth a try (boosted trees give no uncertainty of their own). The
  marginal likelihood is maximised from the same start each time, with no random restart: the
  fit is a deterministic function of the data.
* ``"trees"``: scikit-learn's extremely randomised trees (``ExtraTreesRegressor``, one forest
  of 100 seeded trees for all the margins), the spread of the trees' predictions as the
  uncertainty (floored at 0.05). For margins that jump (a design that starts to hunt), where
  a smooth kernel is a poor prior; trees do not extrapolate a trend, so they explore less.

Features: the numeric columns of :data:`FEATURES` the pool has (the design variables, the
simplified model's quantities and the bender's catalog values, so that what is learned on one
bender carries over to a similar one), each standardised by its mean and standard deviation
over the whole pool (fixed for the search: the same design always has the same features), and
one indicator column per bender.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np

__all__ = ["FEATURES", "Features", "Surrogate", "NAN_MARGIN", "squash", "log_normal_cdf"]

#: the design variables and simplified-model quantities learned on, when the pool has them
FEATURES = (
    "A_r0_mm2",
    "d_mm",
    "x0_mm",
    "x_max_mm",
    "qvr_max_lpm",
    "stroke_margin_um",
    "force_margin_N",
    "q_null_lpm",
    "meter_ratio",
    "L_max_um",
    "F_b_max_N",
    "k_rb_N_per_um",
)

#: a margin m is learned as g(m) = m for |m| <= 1 and sign(m)·(1 + ln|m|) beyond: the order and
#: the sign kept, a failure by 50 times the bound not 50 times as informative as one by 1 time;
#: a NaN metric (margin -inf: never settled) is learned as g(-NAN_MARGIN): a failure, not an
#: infinitely bad one
NAN_MARGIN = 20.0

#: the least predictive sd of the Gaussian process (on the learned scale of :func:`squash`: 5 % of a
#: bound). Without it a model fitted on margins alike (every design so far never settled) claims
#: a certainty that makes z = μ/σ of order 1e9, and ln P so large that the yield's factor is
#: lost in the rounding: every design ties
_SD_FLOOR = 0.05
#: trees of the "trees" surrogate
N_TREES = 100
#: the least predictive sd of the "trees" surrogate (on the learned scale of :func:`squash`)
TREES_SD_FLOOR = 0.05


def log_normal_cdf(z):
    """ln Φ(z), Φ the standard normal distribution function (elementwise; accurate far in the
    lower tail, where Φ itself underflows: the ranking compares such designs too)."""
    from scipy.special import log_ndtr

    return log_ndtr(z)


class Features:
    """The feature matrix of pool rows (see the module docstring)."""

    def __init__(self, pool, columns=None):
        cols = [c for c in (FEATURES if columns is None else columns) if c in pool.columns]
        X = pool[cols].to_numpy(dtype=float) if cols else np.zeros((len(pool), 0))
        keep = []
        for j in range(X.shape[1]):
            col = X[:, j]
            fin = col[np.isfinite(col)]
            if fin.size and np.ptp(fin) > 0:
                keep.append(j)
        self.columns = [cols[j] for j in keep]
        X = X[:, keep]
        fin = [X[np.isfinite(X[:, j]), j] for j in range(X.shape[1])]  # inf, NaN: left out
        self.mean = np.array([f.mean() for f in fin])
        self.std = np.array([f.std() or 1.0 for f in fin])
        self.benders = sorted(set(pool["bender"])) if "bender" in pool.columns else []

    def matrix(self, rows) -> np.ndarray:
        """Standardised features of ``rows`` (NaN and inf as the pool mean, i.e. 0)."""
        X = rows[self.columns].to_numpy(dtype=float) if self.columns else np.zeros((len(rows), 0))
        Z = (X - self.mean) / self.std
        Z = np.where(np.isfinite(Z), Z, 0.0)
        if len(self.benders) > 1:
            b = rows["bender"].to_numpy()
            Z = np.hstack([Z, np.stack([(b == n).astype(float) for n in self.benders], axis=1)])
        return np.ascontiguousarray(Z)


def squash(m):
    """g(m) of :data:`NAN_MARGIN`'s comment (elementwise). A NaN or -inf margin (never settled)
    is learned below every finite one: at g(-NAN_MARGIN), or half a unit below the worst finite
    margin when that is lower; +inf as g(NAN_MARGIN)."""
    m = np.asarray(m, dtype=float)
    fin = np.isfinite(m)
    a = np.abs(np.where(fin, m, 0.0))
    g = np.where(a <= 1.0, m, np.sign(m) * (1.0 + np.log(np.maximum(a, 1.0))))
    floor = -(1.0 + np.log(NAN_MARGIN))
    if fin.any():
        floor = min(floor, float(g[fin].min()) - 0.5)
    g = np.where(fin, g, np.where(m == np.inf, -floor, floor))
    return g


class Surrogate:
    """Models of the worst margin and of each requirement's margin (see the module docstring).

    ``fit(X, margins)``: ``X`` (n, f) features, ``margins`` (n, R) the requirements' margins of
    the n designs confirmed (rows in a fixed order: the pool's); ``probability(X)`` the
    probability of meeting every requirement; ``predict(X)`` the worst margin's mean and sd."""

    def __init__(self, kind: str = "gp", seed: int = 0):
        if kind not in ("gp", "trees"):
            raise ValueError(f"unknown surrogate {kind!r}: choose 'gp' or 'trees'")
        self.kind = kind
        self.seed = int(seed)
        self.models: list = []  # (column index or None for the worst margin, model)

    # ---- one model -------------------------------------------------------------------------
    def _model(self):
        if self.kind == "gp":
            from sklearn.gaussian_process import GaussianProcessRegressor
            from sklearn.gaussian_process.kernels import ConstantKernel, DotProduct, Matern, WhiteKernel

            kernel = (
                ConstantKernel(1.0, (0.1, 1e3)) * Matern(1.0, (0.05, 50.0), nu=2.5)
                + ConstantKernel(0.1, (1e-5, 1e2)) * DotProduct(1.0, (1e-2, 1e2))
                + WhiteKernel(1e-2, (1e-6, 1.0))
            )
            return GaussianProcessRegressor(kernel, normalize_y=True, n_restarts_optimizer=0, random_state=0)
        from sklearn.ensemble import ExtraTreesRegressor

        return ExtraTreesRegressor(n_estimators=N_TREES, min_samples_leaf=1, random_state=self.seed, n_jobs=1)

    def _fit_one(self, X, y):
        y = squash(y)
        # a constant (every design so far failed it alike) is fitted too: near the designs seen
        # the prediction is that constant, far from them the prior's uncertainty returns
        m = self._model()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # ConvergenceWarning at a length-scale bound: still a fit
            m.fit(X, y)
        return ("model", m)

    def fit_margin(self, X, y):
        """One margin's model, fitted on ``X`` and ``y`` (a margin per design) with one BLAS
        thread: what :meth:`fit` maps over the margins (picklable: a process pool's map may run
        it in a worker, and the fit is the same there)."""
        from threadpoolctl import threadpool_limits

        with threadpool_limits(1):
            return self._fit_one(np.asarray(X, dtype=float), y)

    def _predict_one(self, fitted, X):
        what, m = fitted
        if what == "trees":  # one multi-output forest: column j of its outputs
            j = m
            return self._trees_mu[:, j], self._trees_sd[:, j]
        mu, sd = m.predict(X, return_std=True)
        return mu, np.maximum(sd, _SD_FLOOR)

    # ---- all of them -----------------------------------------------------------------------
    def fit(self, X, margins, *, map_fn: Callable = map) -> Surrogate:
        """Fit on ``X`` (n, f) and ``margins`` (n, R); one BLAS thread (a shared machine runs
        many-threaded BLAS ten times slower, and one thread sums in one order: the same fit).

        ``map_fn(fn, *iterables)``: how the Gaussian processes' margins (one model each,
        independent) are fitted: ``map`` here, or a process pool's map (the same models, in
        the same order)."""
        from threadpoolctl import threadpool_limits

        X = np.asarray(X, dtype=float)
        M = np.asarray(margins, dtype=float).reshape(len(X), -1)
        worst = M.min(axis=1) if M.shape[1] else np.zeros(len(X))
        # the requirements that have failed on some design so far (NaN: failed)
        cols = [j for j in range(M.shape[1]) if np.any(~(M[:, j] >= 0))]
        if self.kind == "trees":
            with threadpool_limits(1):
                Y = squash(np.column_stack([worst, *[M[:, j] for j in cols]]))
                forest = self._model()
                forest.fit(X, Y)
            self._forest = forest
            self.models = [(None, ("trees", 0))] + [(j, ("trees", k + 1)) for k, j in enumerate(cols)]
        else:
            ys = [worst] + [M[:, j] for j in cols]
            fitted = list(map_fn(self.fit_margin, [X] * len(ys), ys))
            self.models = list(zip([None, *cols], fitted))
        return self

    def _prepare(self, X):
        if self.kind == "trees":
            per_tree = np.stack([t.predict(X).reshape(len(X), -1) for t in self._forest.estimators_])
            self._trees_mu = per_tree.mean(axis=0)
            self._trees_sd = np.maximum(per_tree.std(axis=0), TREES_SD_FLOOR)

    def predict(self, X):
        """(mean, sd) of the worst margin (on the learned scale of :func:`squash`)."""
        from threadpoolctl import threadpool_limits

        X = np.asarray(X, dtype=float)
        with threadpool_limits(1):
            self._prepare(X)
            return self._predict_one(self.models[0][1], X)

    def log_probability(self, X) -> np.ndarray:
        """ln of the probability that each design meets every requirement (see the module
        docstring)."""
        from threadpoolctl import threadpool_limits

        X = np.asarray(X, dtype=float)
        with threadpool_limits(1):
            self._prepare(X)
            logs = {j: log_normal_cdf(np.divide(*self._predict_one(f, X))) for j, f in self.models}
        worst = logs.pop(None)
        if not logs:
            return worst
        per = np.stack(list(logs.values()))
        upper = np.minimum(worst, per.min(axis=0))
        lower = per.sum(axis=0)
        return 0.5 * (upper + lower)

    def probability(self, X) -> np.ndarray:
        """Probability that each design meets every requirement."""
        return np.exp(self.log_probability(X))
