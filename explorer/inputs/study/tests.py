"""Section ``[tests]``: the full-model tests run on each confirmed design, and the metrics
each kind of test reports (the names ``[requirements]`` may bound).

A length is a quantity (``"0.3 mm"``) or a percentage of the spool stroke ``[main_stage]
max_stroke`` (``"30 %"``). The defaults are the paper's tests for its stage, relative to the
stroke so that they fit any valve: steps to 30, 50, 70 and 100 % of X_max and back to 0, each
repeated three times (the paper's step tests are "repeated over time", its Figure 9; the metrics
are the last repeat's, the virgin step's are the ``_first`` columns, the worst repeat's the
``_worst`` columns, which the requirements are checked against), and sines of amplitude
X_max at 50 and 100 Hz (Tamburrano et al., Energies 13 2267, 2020, Sect. 5)::

    steps = ["30 %", "50 %", "70 %", "100 %"], step_hold = "20 ms", step_zero = "20 ms",
    step_repeats = 3, sines = ["50 Hz", "100 Hz"], sine_amplitude = "100 %", sine_cycles = 3,
    sine_settling_cycles = 2

The section is parsed when the study loads (a malformed value is an error then). The lengths
are checked against the stroke only where the tests run (:func:`resolve_tests`): a command that
runs no test (evaluate, optimise, maps, catalog) never fails on them.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from typing import Any

from explorer.core.errors import StudyError
from explorer.core.units import parse_quantity
from explorer.inputs.study._section import ParseContext, Section, check_table, quantity_schema
from explorer.physics.params import MainStage
from explorer.physics.transient.metrics import WORST_REPEAT_SUFFIX

__all__ = [
    "TestsSpec",
    "parse_tests",
    "resolve_tests",
    "label_length",
    "label_freq",
    "COMMON_METRICS",
    "STEP_METRICS",
    "SINE_METRICS",
    "REPEAT_SUFFIXES",
    "FIRST_SUFFIX",
    "WORST_SUFFIX",
    "WORST_REPEAT_SUFFIX",
    "DEFAULT_STEP_FRACTIONS",
    "SECTION",
]

#: metrics every test reports (explorer.physics.transient.metrics.common_metrics)
COMMON_METRICS = (
    "x_open_max_mm",
    "x_open_max_l_mm",
    "x_open_max_r_mm",
    "v_max_mps",
    "qv_max_lpm",
    "qv_max_l_lpm",
    "qv_max_r_lpm",
    "p_min_bar",
    "V_amp_max_V",
)

#: the null-leakage metrics measured after the last return to zero of every test
NULL_METRICS = (
    "q_null_lpm",
    "q_null_total_lpm",
    "q_null_l_lpm",
    "q_null_r_lpm",
    "x_null_l_um",
    "x_null_r_um",
    "X_null_um",
)

#: metrics a step test reports (those of its last repeat; ``_first`` and ``_worst`` columns too)
STEP_METRICS = (
    COMMON_METRICS
    + (
        "rise_time_ms",
        "overshoot_pct",
        "settling_time_ms",
        "steady_state_error_um",
        "hold_ripple_um",
        "hunting",
        "hunting_amplitude_um",
        "hunting_frequency_Hz",
        "Q_setpoint_lpm",
        "x_hold_l_um",
        "x_hold_r_um",
        "dp_hold_bar",
    )
    + NULL_METRICS
    + ("fall_time_ms",)
)

#: metrics a sine test reports (over its settled cycles; the null leakage after its return to 0)
SINE_METRICS = (
    COMMON_METRICS
    + (
        "phase_lag_deg",
        "phase_lag_shift_deg",
        "amplitude_ratio_db",
        "X_amplitude_mm",
        "X_reached_mm",
        "X_mean_um",
    )
    + NULL_METRICS
)

#: a step metric ``m`` also comes as ``m_first`` (the virgin step) and ``m_worst`` (the worst
#: repeat, with ``m_worst_repeat`` its number, 1 the virgin step, and ``repeats`` the number of
#: repeats). A requirement on a step metric ``m`` is checked against ``m_worst``: it holds only
#: if it holds on every repeat, the virgin step included; one on ``m_first`` against the
#: virgin step alone (explorer.pipeline.checks).
FIRST_SUFFIX = "_first"
WORST_SUFFIX = "_worst"
REPEAT_SUFFIXES = (FIRST_SUFFIX, WORST_SUFFIX)

#: default steps as fractions of the stroke: the paper's 0.3, 0.5, 0.7 and 1 mm on its 1 mm stroke
DEFAULT_STEP_FRACTIONS = (0.3, 0.5, 0.7, 1.0)

_PERCENT = re.compile(r"^\s*([+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)\s*%\s*$")


def label_length(v: float) -> str:
    """Test label of a step [m]: ``"0.3mm"``."""
    return f"{v * 1e3:g}mm"


def label_freq(f: float) -> str:
    """Test label of a sine [Hz]: ``"50Hz"``."""
    return f"{f:g}Hz"


_X_MAX = MainStage().max_stroke


@dataclass(frozen=True)
class TestsSpec:
    """The transient tests run on each confirmed design (SI).

    ``steps`` [m] and ``sine_amplitude`` [m] are for the stroke the study was read with; an entry
    written as a percentage keeps its fraction of the stroke (``step_fractions``,
    ``amplitude_fraction``; None for a length), so :meth:`resolve` gives the tests of any stroke.
    ``given``: the keys the study wrote (the rest are defaults).
    """

    steps: tuple[float, ...] = tuple(f * _X_MAX for f in DEFAULT_STEP_FRACTIONS)
    step_hold: float = 20e-3
    step_zero: float = 20e-3
    step_repeats: int = 3
    sines: tuple[float, ...] = (50.0, 100.0)
    sine_amplitude: float = _X_MAX
    sine_cycles: int = 3
    sine_settling_cycles: int = 2
    step_fractions: tuple[float | None, ...] = DEFAULT_STEP_FRACTIONS
    amplitude_fraction: float | None = 1.0
    given: frozenset = field(default=frozenset(), compare=False)

    @property
    def labels(self) -> list[str]:
        return [label_length(s) for s in self.steps] + [label_freq(f) for f in self.sines]

    @property
    def kinds(self) -> list[str]:
        """``"step"`` or ``"sine"`` for each of :attr:`labels`."""
        return ["step"] * len(self.steps) + ["sine"] * len(self.sines)

    def resolve(self, X_max: float, where: str = "") -> TestsSpec:
        """The tests for stroke ``X_max`` [m], checked: a length beyond the stroke is a StudyError
        that says whether the value was written in the study or is a default."""

        def length(value, frac, key, i=None):
            v = value if frac is None else frac * X_max
            if v > X_max * (1 + 1e-12):
                written = (
                    f"{v * 1e3:g} mm" if frac is None else f"{frac * 100:g} % of the stroke ({v * 1e3:g} mm)"
                )
                origin = "given in the study" if key in self.given else "the default"
                idx = "" if i is None else f"[{i}]"
                raise StudyError(
                    f"{where} [tests].{key}{idx}: {written}, {origin}, exceeds the spool stroke "
                    f"max_stroke = {X_max * 1e3:g} mm; write a length up to the stroke or a "
                    f"percentage up to 100 %"
                )
            return v

        steps = tuple(
            length(s, f, "steps", i) for i, (s, f) in enumerate(zip(self.steps, self.step_fractions))
        )
        amp = (
            length(self.sine_amplitude, self.amplitude_fraction, "sine_amplitude")
            if self.sines
            else self.sine_amplitude
            if self.amplitude_fraction is None
            else self.amplitude_fraction * X_max
        )
        return dataclasses.replace(self, steps=steps, sine_amplitude=amp)

    def to_dict(self) -> dict:
        steps = [
            f"{s!r} m" if f is None else f"{f * 100:g} %" for s, f in zip(self.steps, self.step_fractions)
        ]
        amp = (
            f"{self.sine_amplitude!r} m"
            if self.amplitude_fraction is None
            else f"{self.amplitude_fraction * 100:g} %"
        )
        return {
            "steps": steps,
            "step_hold": f"{self.step_hold!r} s",
            "step_zero": f"{self.step_zero!r} s",
            "step_repeats": self.step_repeats,
            "sines": [f"{f!r} Hz" for f in self.sines],
            "sine_amplitude": amp,
            "sine_cycles": self.sine_cycles,
            "sine_settling_cycles": self.sine_settling_cycles,
        }


def _length(value, here: str, X_max: float) -> tuple[float, float | None]:
    """A length: a quantity [m], or a percentage of the stroke (``"30 %"``); > 0.
    Returns (length for ``X_max`` [m], fraction or None)."""
    if isinstance(value, str):
        m = _PERCENT.match(value)
        if m:
            f = float(m.group(1)) / 100.0
            if not 0 < f < float("inf"):
                raise StudyError(f"{here}: {value!r} must be a finite percentage > 0 of the stroke")
            return f * X_max, f
    v = parse_quantity(value, "m", here)
    if v <= 0:
        raise StudyError(f'{here}: {value!r} must be > 0 (a length, or a percentage of the stroke: "30 %")')
    return v, None


def _stroke(ctx: ParseContext | None) -> float:
    """The stroke of the study being read [m] (its [main_stage] parses it; an error there is
    reported by that section, read before this one)."""
    table = (ctx.data.get("main_stage") if ctx is not None and isinstance(ctx.data, dict) else None) or {}
    value = table.get("max_stroke") if isinstance(table, dict) else None
    if value is None:
        return _X_MAX
    try:
        return parse_quantity(value, "m", "")
    except StudyError:
        return _X_MAX


def parse_tests(table, where: str, ctx: ParseContext | None = None) -> TestsSpec:
    known = [
        f.name
        for f in dataclasses.fields(TestsSpec)
        if f.name not in ("step_fractions", "amplitude_fraction", "given")
    ]
    check_table(where, "tests", table, known)
    X_max = _stroke(ctx)
    kw: dict[str, Any] = {}
    for key, value in table.items():
        here = f"{where} [tests].{key}"
        if key in ("steps", "sines"):
            if not isinstance(value, list):
                raise StudyError(
                    f'{here}: write a list, e.g. ["30 %", "1 mm"]'
                    if key == "steps"
                    else f'{here}: write a list, e.g. ["50 Hz"]'
                )
            if key == "steps":
                pairs = [_length(v, f"{here}[{i}]", X_max) for i, v in enumerate(value)]
                kw["steps"] = tuple(p[0] for p in pairs)
                kw["step_fractions"] = tuple(p[1] for p in pairs)
            else:
                vals = tuple(parse_quantity(v, "Hz", f"{here}[{i}]") for i, v in enumerate(value))
                if any(v <= 0 for v in vals):
                    raise StudyError(f"{here}: frequencies must be > 0 Hz")
                kw[key] = vals
        elif key in ("step_repeats", "sine_cycles", "sine_settling_cycles"):
            lo = 0 if key == "sine_settling_cycles" else 1
            if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= 1000:
                raise StudyError(f"{here}: {value!r} must be a whole number from {lo} to 1000")
            kw[key] = value
        elif key == "sine_amplitude":
            kw["sine_amplitude"], kw["amplitude_fraction"] = _length(value, here, X_max)
        else:
            v = parse_quantity(value, "s", here)
            if v <= 0:
                raise StudyError(f"{here}: {value!r} must be > 0")
            kw[key] = v
    spec = TestsSpec(**kw, given=frozenset(table))
    if "steps" not in table:
        spec = dataclasses.replace(spec, steps=tuple(f * X_max for f in DEFAULT_STEP_FRACTIONS))
    if "sine_amplitude" not in table:
        spec = dataclasses.replace(spec, sine_amplitude=X_max)
    if not spec.steps and not spec.sines:
        raise StudyError(f"{where} [tests]: no test left (steps and sines are both empty)")
    return spec


def resolve_tests(study, where: str | None = None) -> TestsSpec:
    """The study's tests for its stroke, checked against it (call where the tests run)."""
    return study.tests.resolve(study.main_stage.max_stroke, study.source if where is None else where)


def _schema() -> dict:
    whole = lambda lo, what: {"type": "integer", "minimum": lo, "maximum": 1000, "description": what}  # noqa: E731
    length = {
        "anyOf": [
            quantity_schema("m"),
            {
                "type": "string",
                "pattern": r"^\s*[0-9.]+\s*%\s*$",
                "description": "percentage of [main_stage] max_stroke",
            },
        ]
    }
    return {
        "type": "object",
        "title": "[tests]",
        "additionalProperties": False,
        "description": (TestsSpec.__doc__ or "").strip(),
        "properties": {
            "steps": {"type": "array", "items": length, "description": "step demands 0 -> s -> 0"},
            "step_hold": quantity_schema("s", "time held at the step"),
            "step_zero": quantity_schema("s", "time held at zero after the step"),
            "step_repeats": whole(1, "repeats of each step (metrics of the last; _first: the virgin step)"),
            "sines": {
                "type": "array",
                "items": quantity_schema("Hz"),
                "description": "sine demand frequencies",
            },
            "sine_amplitude": dict(length, description="sine demand amplitude"),
            "sine_cycles": whole(1, "cycles measured"),
            "sine_settling_cycles": whole(0, "cycles run before measuring"),
        },
    }


SECTION = Section(
    "tests", lambda t, ctx: parse_tests(t, ctx.where, ctx), TestsSpec, lambda t: t.to_dict(), _schema
)
