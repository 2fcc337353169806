"""What the full model said about one design, as the search learns it: every value each
requirement must hold on, and the signed margin of each requirement.

An :class:`Outcome` holds, per requirement in force, the values it is checked on, each named by
where it comes from: ``"nominal"`` (the last repeat of a step at the nominal unknowns),
``"worst repeat"`` (the ``<metric>_worst`` column: every repeat counts), ``"first repeat"``,
``"band max"`` / ``"band min"`` (the worst case over the ``[unknowns]`` sample, against an upper
or a lower bound). A requirement is met only when every one of its values is (a NaN, "never
settled", fails); a design passes when every requirement is met and no simulation failed.

The margin of a requirement on a value is signed and relative to its bound, so that margins of
different metrics are comparable for the surrogate: ``(bound - value)/scale`` for an upper
bound, ``(value - bound)/scale`` for a lower one, the smaller of the two for a range, with
``scale`` = |bound| (half the width for a range around 0; 1 for a bound 0). A requirement's
margin is the least over its values; a value that is NaN or missing has margin ``-inf``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

__all__ = [
    "Outcome",
    "requirement_margin",
    "worst_observation",
    "outcome_from_runs",
    "failed_outcome",
    "NOMINAL",
    "WORST_REPEAT",
    "FIRST_REPEAT",
    "BAND_MAX",
    "BAND_MIN",
]

NOMINAL, WORST_REPEAT, FIRST_REPEAT, BAND_MAX, BAND_MIN = (
    "nominal",
    "worst repeat",
    "first repeat",
    "band max",
    "band min",
)


def _scale(req) -> float:
    lo, hi = req.min, req.max
    if lo is not None and hi is not None:
        w = 0.5 * (hi - lo)
        return w if w > 0 else max(abs(lo), abs(hi), 1.0)
    b = hi if hi is not None else lo
    return abs(b) if b else 1.0


def requirement_margin(req, value) -> float:
    """Signed relative margin of requirement ``req`` (:class:`explorer.inputs.study.requirements.Requirement`)
    on ``value`` (its display unit): >= 0 met (> 0 for a strict bound), < 0 failed, ``-inf`` for
    a missing or NaN value. Agrees with ``req.check(value)`` except exactly on a strict bound."""
    if value is None or isinstance(value, bool) or not isinstance(value, (int, float)):
        return -math.inf
    v = float(value)
    if not math.isfinite(v):
        return -math.inf
    s = _scale(req)
    m = math.inf
    if req.max is not None:
        m = min(m, (req.max - v) / s)
    if req.min is not None:
        m = min(m, (v - req.min) / s)
    return m


def worst_observation(req, observations: Mapping[str, float]) -> tuple[str, float, float]:
    """(where, value, margin) of the value of ``observations`` (where -> value) that meets
    ``req`` least; ``("", nan, -inf)`` when there is none."""
    best = ("", math.nan, -math.inf)
    first = True
    for where, v in observations.items():
        m = requirement_margin(req, v)
        if first or m < best[2]:
            best = (where, float(v) if isinstance(v, (int, float)) else math.nan, m)
            first = False
    return best


@dataclass(frozen=True)
class Outcome:
    """The full model's answer for one design (``design``: its id, the ``rank`` column of the
    search's pool).

    ``observations``: requirement name -> {where: value} (see the module docstring);
    ``simulations``: the full-model runs the design costs a cold run (tuning, tests, band),
    the same number when its runs come from the cache, so that a resumed run spends the budget
    as the first did; ``success``: every simulation ran; ``band``: the values include the
    ``[unknowns]`` band's worst case."""

    design: int
    observations: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    simulations: int = 0
    success: bool = True
    message: str = ""
    band: bool = False

    def margin(self, req) -> float:
        """The margin of requirement ``req``: the least over its values (-inf when it has none,
        or when a simulation failed)."""
        if not self.success:
            return -math.inf
        return worst_observation(req, self.observations.get(req.name, {}))[2]

    def margins(self, requirements) -> list[float]:
        return [self.margin(r) for r in requirements]

    def verdicts(self, requirements) -> list[dict]:
        """One record per requirement: ``requirement, bound, value`` (the worst), ``where``
        (which run gave it), ``margin``, ``met``."""
        out = []
        for r in requirements:
            obs = self.observations.get(r.name, {})
            where, value, m = worst_observation(r, obs)
            met = self.success and bool(obs) and all(r.check(v) for v in obs.values())
            out.append(
                {
                    "requirement": r.name,
                    "bound": r.bound(),
                    "value": value,
                    "where": where if self.success else "simulation failed",
                    "margin": m if self.success else -math.inf,
                    "met": bool(met),
                }
            )
        return out

    def failed(self, requirements) -> list[dict]:
        """The verdicts of :meth:`verdicts` not met."""
        return [v for v in self.verdicts(requirements) if not v["met"]]

    def passes(self, requirements) -> bool:
        """Every requirement met on every one of its values, and every simulation ran."""
        return self.success and not self.failed(requirements)

    def to_json_dict(self) -> dict:
        return {
            "design": int(self.design),
            "observations": {k: dict(v) for k, v in self.observations.items()},
            "simulations": int(self.simulations),
            "success": bool(self.success),
            "message": self.message,
            "band": bool(self.band),
        }


def failed_outcome(design: int, message: str, simulations: int = 0) -> Outcome:
    """The outcome of a design whose simulations failed: every requirement fails."""
    return Outcome(int(design), {}, int(simulations), False, message)


def outcome_from_runs(
    design: int,
    metrics: Mapping[str, Mapping[str, float]],
    success: Mapping[str, bool] | bool,
    requirements,
    *,
    band=None,
    simulations: int = 0,
    message: str = "",
) -> Outcome:
    """An :class:`Outcome` from a design's confirmation runs and its band.

    ``metrics``: test label -> {metric: value} (the confirmation's records, as
    ``requirements.csv`` reads them); ``success``: test label -> bool, or one bool; ``band``: the
    design's :class:`explorer.analysis.control.bands.BandResult` (None: no band). For each
    requirement (metric m at test t): the nominal ``m``, the worst repeat ``m_worst`` and the
    first ``m_first`` when the test reports them, and from the band the largest value of ``m``
    and ``m_worst`` against an upper bound, the smallest against a lower one."""
    ok = all(success.values()) if isinstance(success, Mapping) else bool(success)
    bands = {}
    if band is not None:
        bands = {(b.test, b.metric): b for b in band.bands}
    obs: dict = {}
    for r in requirements:
        m = metrics.get(r.test, {}) if r.test is not None else {}
        o: dict = {NOMINAL: m.get(r.metric, math.nan)}
        if not r.metric.endswith(("_worst", "_first")):
            for suffix, where in (("_worst", WORST_REPEAT), ("_first", FIRST_REPEAT)):
                if r.metric + suffix in m:
                    o[where] = m[r.metric + suffix]
        for name in (r.metric, r.metric + "_worst"):
            b = bands.get((r.test, name))
            if b is None:
                continue
            tag = "" if name == r.metric else " (worst repeat)"
            if r.max is not None:
                o[BAND_MAX + tag] = b.max
            if r.min is not None:
                o[BAND_MIN + tag] = b.min
        obs[r.name] = {k: (float(v) if isinstance(v, (int, float)) else math.nan) for k, v in o.items()}
    return Outcome(int(design), obs, int(simulations), ok, message, band is not None)
