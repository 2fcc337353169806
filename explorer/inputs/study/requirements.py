"""Section ``[requirements]``: bounds on the full model's metrics, with the defaults a valve
engineer would set, and the verdict of one bound on one value.

A key is a metric name (its display unit in the name), optionally ``_at_<test>`` for one test;
without it the bound applies to every test that reports the metric::

    [requirements]
    rise_time_ms = "<= 7"                  # or "< 7", ">= 3", "> 3"
    steady_state_error_um = {min = -10, max = 10}
    rise_time_ms_at_0.3mm = "<= 12"        # this test only (the others keep their bound)
    overshoot_pct = "off"                  # switch a default off (or: overshoot_pct = false)
    phase_lag_deg_at_100Hz = "off"         # ... at one test only
    defaults = false                       # only the bounds written here ("off" works too)

The defaults (:data:`DEFAULT_REQUIREMENTS`) are in force unless switched off; a key written in
the study replaces the default of the same metric (for every test, or for the one it names).
A bound is met only by a finite value inside it: a metric that is NaN (the set point never
reached, never settled) fails, and is named as such (:meth:`Requirement.verdict`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass

from explorer.core.errors import StudyError
from explorer.inputs.study._section import Section, nearest
from explorer.inputs.study.tests import REPEAT_SUFFIXES, SINE_METRICS, STEP_METRICS, resolve_tests

__all__ = [
    "Requirement",
    "Requirements",
    "DefaultRequirement",
    "DEFAULT_REQUIREMENTS",
    "parse_requirements",
    "effective_requirements",
    "study_requirements",
    "group_requirements",
    "requirements_lines",
    "STEADY_WINDOW",
    "MET",
    "FAILED",
    "NOT_REACHED",
    "SECTION",
]

#: verdicts of one requirement on one test
MET, FAILED, NOT_REACHED = "met", "failed", "not reached"

#: length [s] of the window at the end of each hold over which the steady-state error and the
#: hold ripple are measured (``average_time`` of :func:`explorer.physics.transient.metrics.step_metrics`;
#: a test holds the two equal)
STEADY_WINDOW = 5e-3

#: what a NaN of a metric means (the metric's definition in explorer.physics.transient.metrics)
NAN_MEANING = {
    "rise_time_ms": "set point never reached",
    "settling_time_ms": "never settled",
    "fall_time_ms": "never returned below 10 % of the step",
}


def _nan_meaning(metric: str) -> str:
    return NAN_MEANING.get(_base_metric(metric), "no finite value")


def _fmt(v: float) -> str:
    return f"{v:g}"


@dataclass(frozen=True)
class Requirement:
    """A bound on metric ``metric`` of test ``test`` (a label such as ``"0.3mm"``; None: every
    test that reports it), in the metric's display unit. ``origin`` is ``"study"`` or
    ``"default"``; ``reason`` says why (the defaults')."""

    metric: str
    test: str | None = None
    max: float | None = None
    min: float | None = None
    strict: bool = False
    origin: str = "study"
    reason: str = ""

    @property
    def name(self) -> str:
        return self.metric + (f"_at_{self.test}" if self.test else "")

    def bound(self) -> str:
        """The bound alone: ``"<= 7"``, ``">= 3"``, ``"in [-10, 10]"``."""
        lo, hi = self.min, self.max
        if lo is not None and hi is not None:
            if self.strict:
                return f"in ({_fmt(lo)}, {_fmt(hi)})"
            if lo == -hi:
                return f"within ±{_fmt(hi)}"
            return f"in [{_fmt(lo)}, {_fmt(hi)}]"
        if hi is not None:
            return f"{'<' if self.strict else '<='} {_fmt(hi)}"
        return f"{'>' if self.strict else '>='} {_fmt(lo)}"

    def text(self) -> str:
        return f"{self.name} {self.bound()}"

    def check(self, value) -> bool:
        """True only for a finite value inside the bound."""
        return self.verdict(value)[0] == MET

    def verdict(self, value) -> tuple[str, str]:
        """(verdict, detail): MET; FAILED with the value; NOT_REACHED for a missing or NaN
        value, with what it means ("set point never reached", "never settled")."""
        if value is None or isinstance(value, bool) or not isinstance(value, (int, float)):
            return NOT_REACHED, "not reported"
        value = float(value)
        if not math.isfinite(value):
            return NOT_REACHED, _nan_meaning(self.metric)
        ok = True
        if self.max is not None:
            ok &= value < self.max if self.strict else value <= self.max
        if self.min is not None:
            ok &= value > self.min if self.strict else value >= self.min
        return (MET, f"{value:.4g}") if ok else (FAILED, f"{value:.4g} not {self.bound()}")

    def to_record(self) -> dict:
        """A JSON record: requirement, metric, test, bound, min, max, strict, origin, reason."""
        return {
            "requirement": self.name,
            "metric": self.metric,
            "test": self.test,
            "bound": self.bound(),
            "min": self.min,
            "max": self.max,
            "strict": self.strict,
            "origin": self.origin,
            "reason": self.reason,
        }

    def to_value(self):
        """The study-file form of the bound (read back by :func:`parse_requirements`)."""
        if self.min is not None and self.max is not None:
            return {"min": self.min, "max": self.max}
        if self.max is not None:
            return f"{'<' if self.strict else '<='} {self.max!r}"
        return f"{'>' if self.strict else '>='} {self.min!r}"


@dataclass(frozen=True)
class DefaultRequirement:
    """A default bound: study key ``key`` (a metric name), the kind of test it applies to
    (``"step"``, ``"sine"`` or ``"any"``: every test that reports the metric), the rule as text,
    its reason, and ``bounds(X_max, tests) -> (min, max)`` in the metric's display unit from the
    stroke [m] and the study's tests (a resolved :class:`~explorer.inputs.study.tests.TestsSpec`)."""

    key: str
    kind: str
    rule: str
    reason: str
    bounds: Callable


def _ripple(X_max, tests):
    return None, 0.02 * X_max * 1e6


def _sse(X_max, tests):
    e = 0.01 * X_max * 1e6
    return -e, e


def _settling(X_max, tests):
    hold = tests.step_hold
    return None, max(hold - STEADY_WINDOW, hold / 2) * 1e3


#: The defaults, in force unless a study switches them off (``key = "off"``). Each is a study
#: key of ``[requirements]``; its value for a study follows from the stroke and the tests.
DEFAULT_REQUIREMENTS: tuple[DefaultRequirement, ...] = (
    DefaultRequirement(
        "rise_time_ms",
        "step",
        "<= 7 ms at every step",
        "the paper's stage is designed to match the about 7 ms rise time of the commercial valve it "
        "is compared with (Tamburrano et al., Energies 13 2267, 2020, Sect. 5)",
        lambda X, T: (None, 7.0),
    ),
    DefaultRequirement(
        "overshoot_pct",
        "step",
        "<= 10 % at every step",
        "a well-damped position loop (damping ratio about 0.6 or more); more overshoots the "
        "demanded flow by more than a tenth",
        lambda X, T: (None, 10.0),
    ),
    DefaultRequirement(
        "settling_time_ms",
        "step",
        "<= step_hold - 5 ms at every step (within ±2 % of the set point)",
        "the spool must be inside the ±2 % band before the last 5 ms of the hold, where the "
        "steady-state error and the ripple are measured; never settled (NaN) fails",
        _settling,
    ),
    DefaultRequirement(
        "hold_ripple_um",
        "step",
        "<= 2 % of max_stroke peak to peak at every step",
        "a limit cycle at hold of ±1 % of the stroke is a ±1 % flow ripple, the resolution class "
        "of a servovalve; the error split's hunting (30-120 µm on a 1 mm stroke) fails it",
        _ripple,
    ),
    DefaultRequirement(
        "steady_state_error_um",
        "step",
        "within ±1 % of max_stroke at every step",
        "1 % of the stroke is 1 % of rated flow, the null-shift and resolution class of a servovalve",
        _sse,
    ),
    DefaultRequirement(
        "q_null_lpm",
        "any",
        "<= 0.06 L/min per valve after every test",
        "a tenth of the 0.6 L/min a flapper-nozzle pilot stage bleeds at null (Moog series 30, "
        "210 bar, as the paper quotes): the pilot's reason to exist; measured after motion",
        lambda X, T: (None, 0.06),
    ),
    DefaultRequirement(
        "phase_lag_deg",
        "sine",
        "<= 90 deg at every sine test",
        "the frequency of 90 deg lag is a servovalve's bandwidth (ISO 10770-1); a sine test "
        "above it is one the valve does not follow",
        lambda X, T: (None, 90.0),
    ),
)

_DEFAULT_BY_KEY = {d.key: d for d in DEFAULT_REQUIREMENTS}


@dataclass(frozen=True)
class Requirements:
    """The section as written: explicit bounds, keys switched off, whether the defaults apply."""

    explicit: tuple[Requirement, ...] = ()
    off: tuple[str, ...] = ()
    defaults: bool = True

    def __iter__(self):
        return iter(self.explicit)

    def __len__(self):
        return len(self.explicit)

    def to_dict(self) -> dict:
        out: dict = {}
        if not self.defaults:
            out["defaults"] = False
        for key in self.off:
            out[key] = "off"
        for r in self.explicit:
            out[r.name] = r.to_value()
        return out


# ---- parsing ------------------------------------------------------------------------------

_OPS = {
    "<=": ("max", False),
    "<": ("max", True),
    "≤": ("max", False),
    ">=": ("min", False),
    ">": ("min", True),
    "≥": ("min", False),
}
_NUMBER = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
_BOUND = re.compile(rf"^\s*(<=|>=|<|>|≤|≥)\s*({_NUMBER})\s*$")
_ALLOWED = (
    'write a bound such as "<= 7", "< 7", ">= 3" or "> 3" (a finite number in the unit of the '
    'name), a table {min = …, max = …} with min <= max, or "off"'
)


def _split_key(key: str) -> tuple[str, str | None]:
    if "_at_" in key:
        metric, test = key.split("_at_", 1)
        return metric, test
    return key, None


def _base_metric(metric: str) -> str:
    """The metric a ``_first`` / ``_worst`` column repeats."""
    for suffix in REPEAT_SUFFIXES:
        if metric.endswith(suffix):
            return metric[: -len(suffix)]
    return metric


def _finite_number(v, here: str, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise StudyError(f"{here}: {what} = {v!r} is not a number; {_ALLOWED}")
    v = float(v)
    if not math.isfinite(v):
        raise StudyError(f"{here}: {what} = {v!r} must be a finite number; {_ALLOWED}")
    return v


def _flatten(table: dict):
    """(key, value) pairs with TOML's dotted keys joined back: ``rise_time_ms_at_0.3mm = "off"``
    reads as ``{"rise_time_ms_at_0": {"3mm": "off"}}`` (a test label with a decimal point)."""
    for key, value in table.items():
        if (
            isinstance(key, str)
            and "_at_" in key
            and isinstance(value, dict)
            and value
            and not set(value) <= {"min", "max"}
        ):
            for k2, v2 in _flatten(value):
                yield f"{key}.{k2}", v2
        else:
            yield key, value


def parse_requirements(table, where: str, known_metrics=STEP_METRICS + SINE_METRICS) -> Requirements:
    """Parse ``[requirements]``; ``known_metrics``: the metric names the tests report.

    Raises StudyError (one line: file, key, value, what is allowed) for an unknown metric, a
    malformed bound (``"<= 7e"``, ``"<= ."``), an empty or inverted table (``{}``,
    ``{min = 5, max = 1}``), a non-finite number, or ``"off"`` for a metric with no default.
    """
    if not isinstance(table, dict):
        raise StudyError(f"{where} [requirements] must be a table of bounds, not {table!r}")
    known = set(known_metrics)
    explicit, off, defaults = [], [], True
    for key, value in _flatten(table):
        here = f"{where} [requirements].{key}"
        if key == "defaults":
            if value in (False, "off"):
                defaults = False
            elif value in (True, "on"):
                defaults = True
            else:
                raise StudyError(
                    f"{here}: {value!r}; write true (the default requirements apply) or "
                    f'false / "off" (only the bounds written here)'
                )
            continue
        if not isinstance(key, str):
            raise StudyError(f"{where} [requirements]: key {key!r} must be a metric name")
        metric, test = _split_key(key)
        if _base_metric(metric) not in known:
            raise StudyError(
                f"{where} [requirements]: unknown metric {metric!r}{nearest(metric, known)} "
                f"(append _at_<test> for one test, e.g. phase_lag_deg_at_50Hz)"
            )
        if test is not None and not test:
            raise StudyError(f"{here}: no test after _at_ (e.g. rise_time_ms_at_1mm)")
        if value is False or (isinstance(value, str) and value.strip().lower() == "off"):
            if metric not in _DEFAULT_BY_KEY:
                raise StudyError(
                    f"{here}: {value!r} switches a default off, and {metric!r} has none; "
                    f"the defaults are {', '.join(_DEFAULT_BY_KEY)}"
                )
            off.append(key)
            continue
        if isinstance(value, str):
            m = _BOUND.match(value)
            if not m:
                raise StudyError(f"{here}: {value!r} is not a bound; {_ALLOWED}")
            side, strict = _OPS[m.group(1)]
            num = float(m.group(2))
            if not math.isfinite(num):
                raise StudyError(f"{here}: {value!r}: the number must be finite; {_ALLOWED}")
            explicit.append(Requirement(metric, test, strict=strict, **{side: num}))
        elif isinstance(value, dict):
            for k in value:
                if k not in ("min", "max"):
                    raise StudyError(f"{here}: unknown key {k!r} in {value!r}; {_ALLOWED}")
            if not value:
                raise StudyError(f"{here}: {{}} bounds nothing; {_ALLOWED}")
            lo = _finite_number(value["min"], here, "min") if "min" in value else None
            hi = _finite_number(value["max"], here, "max") if "max" in value else None
            if lo is not None and hi is not None and lo > hi:
                raise StudyError(f"{here}: min = {lo:g} is above max = {hi:g}: no value meets it; {_ALLOWED}")
            explicit.append(Requirement(metric, test, max=hi, min=lo))
        else:
            raise StudyError(f"{here}: {value!r} is not a bound; {_ALLOWED}")
    return Requirements(tuple(explicit), tuple(off), defaults)


# ---- the requirements in force ------------------------------------------------------------


def effective_requirements(
    spec: Requirements | None, X_max: float, tests, reports: dict, where: str = ""
) -> tuple[Requirement, ...]:
    """Every requirement in force, one per (metric, test): the defaults (unless switched off or
    replaced by a key of the study) then the study's own.

    X_max [m]: the spool stroke; tests: the resolved tests (``labels``, ``kinds``, ``step_hold``);
    reports: kind -> the metric names a test of that kind reports. Raises StudyError for a key
    naming a test the study does not run, or a metric no test of the study reports.
    """
    spec = spec if spec is not None else Requirements()
    kinds = dict(zip(tests.labels, tests.kinds))
    written = {(r.metric, r.test) for r in spec.explicit}
    for key in spec.off:
        _check_test(_split_key(key), kinds, reports, where, key)
    for r in spec.explicit:
        _check_test((r.metric, r.test), kinds, reports, where, r.name)
    out: list[Requirement] = []
    if spec.defaults:
        for d in DEFAULT_REQUIREMENTS:
            lo, hi = d.bounds(X_max, tests)
            for label, kind in kinds.items():
                if d.kind not in ("any", kind) or d.key not in reports[kind]:
                    continue
                if d.key in spec.off or f"{d.key}_at_{label}" in spec.off:
                    continue
                if (d.key, None) in written or (d.key, label) in written:
                    continue
                out.append(Requirement(d.key, label, max=hi, min=lo, origin="default", reason=d.reason))
    for r in spec.explicit:
        labels = (
            [r.test]
            if r.test
            else [
                lab
                for lab, kind in kinds.items()
                if _base_metric(r.metric) in reports[kind] and (r.metric, lab) not in written
            ]
        )
        for lab in labels:
            out.append(Requirement(r.metric, lab, r.max, r.min, r.strict, "study", r.reason))
    return tuple(out)


def _check_test(metric_test, kinds, reports, where, key):
    metric, test = metric_test
    here = f"{where} [requirements].{key}"
    base = _base_metric(metric)
    if test is not None:
        if test not in kinds:
            raise StudyError(f"{here}: no test {test!r}; the tests are {', '.join(kinds)}")
        if base not in reports[kinds[test]]:
            raise StudyError(
                f"{here}: a {kinds[test]} test does not report {metric!r}; it reports "
                + ", ".join(reports[kinds[test]])
            )
    elif not any(base in reports[k] for k in kinds.values()):
        raise StudyError(f"{here}: no test of this study reports {metric!r}")


def group_requirements(reqs) -> list[dict]:
    """The requirements in force grouped for display: one entry per (metric, bound, origin)
    with the tests it applies to (``{"metric", "bound", "tests", "origin", "reason"}``)."""
    groups: dict = {}
    for r in reqs:
        key = (r.metric, r.bound(), r.origin)
        g = groups.setdefault(
            key, {"metric": r.metric, "bound": r.bound(), "tests": [], "origin": r.origin, "reason": r.reason}
        )
        g["tests"].append(r.test)
    return list(groups.values())


def study_requirements(study, tests=None) -> tuple[Requirement, ...]:
    """The requirements in force for ``study`` (defaults included), one per (metric, test), for
    its stroke and its tests (``tests``: the resolved tests, default ``resolve_tests(study)``)."""
    tests = resolve_tests(study) if tests is None else tests
    return effective_requirements(
        study.requirements,
        study.main_stage.max_stroke,
        tests,
        {"step": STEP_METRICS, "sine": SINE_METRICS},
        study.source,
    )


def requirements_lines(reqs, width: int = 118) -> list[str]:
    """The requirements in force as short lines for a console (``width`` characters at most):
    ``rise_time_ms <= 7 at 0.3mm 0.5mm 0.7mm 1mm (default)``."""
    if not reqs:
        return ["requirements: none in force, every confirmed design is 'unchecked'"]
    lines = [f"requirements in force ({len(reqs)} checks; 'default' ones from the stroke and the tests):"]
    for g in group_requirements(reqs):
        line = f"  {g['metric']} {g['bound']} at {' '.join(g['tests'])} ({g['origin']})"
        lines.append(line if len(line) <= width else line[: width - 1] + "…")
    return lines


def _schema() -> dict:
    bound = {
        "anyOf": [
            {"type": "string", "pattern": _BOUND.pattern},
            {"const": "off"},
            {"const": False},
            {
                "type": "object",
                "additionalProperties": False,
                "minProperties": 1,
                "properties": {"min": {"type": "number"}, "max": {"type": "number"}},
            },
        ]
    }
    metrics = sorted(set(STEP_METRICS) | set(SINE_METRICS))
    defaults = "; ".join(f"{d.key}: {d.rule} ({d.reason})" for d in DEFAULT_REQUIREMENTS)
    return {
        "type": "object",
        "title": "[requirements]",
        "description": (
            "bounds on full-model metrics (unit in the name); append _at_<test> for one test; "
            '"off" or false switches a default off; defaults = false keeps only the bounds '
            f"written. Defaults: {defaults}"
        ),
        "properties": {"defaults": {"type": "boolean", "default": True}},
        "propertyNames": {
            "pattern": "^(defaults|(" + "|".join(map(re.escape, metrics)) + ")(_first|_worst)?(_at_.+)?)$"
        },
        "additionalProperties": bound,
    }


def _check_requirements(study, where: str) -> None:
    """Every requirement names a test the study runs and a metric that test reports
    (``rise_time_ms_at_2mm`` on a 1 mm stroke, ``rise_time_ms_at_50Hz``): an error when the
    study is loaded, in every command, not only when a run confirms designs. A study whose tests
    do not fit its stroke loads (commands that run no test work) and fails where tests run."""
    try:
        tests = resolve_tests(study)
    except StudyError:
        return
    study_requirements(study, tests)


SECTION = Section(
    "requirements",
    lambda t, ctx: parse_requirements(t, ctx.where),
    Requirements,
    lambda r: r.to_dict(),
    _schema,
    _check_requirements,
)
