"""Section ``[tuning]``: whether each confirmed design gets its own PID, and how it is tuned.

    [tuning]
    mode = "auto"                 # each design tuned on the full model; "fixed": the [controller] gains
    K_p = { min = "1 V/mm", max = "100 V/mm" }
    K_I = { min = "20 V/(mm*s)", max = "20000 V/(mm*s)" }
    K_D = { min = "0.0005 V*s/mm", max = "0.1 V*s/mm" }
    filter_coefficient = { min = "300 1/s", max = "30000 1/s" }
    anti_windup = ["none", "clamping"]   # the options searched
    structures = ["pid", "pi", "pid+ci", "pi+ci", "pid+dbc", "pid+ci+dbc"]   # [controller].structure searched
    max_simulations = 300          # full-model step tests per design
    scan = 12                      # first-stage candidates per anti-windup option
    seed = 0
    repeats = "study"              # repeats of each step while tuning (default: the [tests] value)
    margin = 0.1                   # tune against each requirement's bound moved inside by 10 % of it
    every_repeat = true            # a step requirement holds only if it holds on the worst repeat

``margin`` (a fraction in [0, 1)): the search meets the requirements with each bound tightened
by that fraction of its value (``overshoot_pct <= 10`` is tuned as ``<= 9``, ``within ±10 um``
as ``within ±9 um``), and the gains it finds are then checked against the bounds as written
(``tuning_feasible``, ``tuning_missed``). The physical reason: the gains are set on a real
amplifier to a few per cent, and the parameters the paper leaves open move the overshoot and
the settling by more, so gains tuned onto a bound fail on the bench. 0 tunes onto the bounds.

The search and the reasons for the defaults are in :mod:`explorer.analysis.control.tuning`. The tuning keys
live here, not in ``[controller]``: that section is the controller of the physics model
(:class:`explorer.physics.transient.model_params.Controller`), every key of which is a parameter of a run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from explorer.core.errors import StudyError
from explorer.core.units import format_quantity, parse_quantity
from explorer.inputs.study._section import Section, check_table, quantity_schema
from explorer.physics.transient.model_params import STRUCTURES

__all__ = ["Tuning", "parse_tuning", "MODES", "GAIN_UNITS", "SECTION"]

#: tuning modes: "auto" tunes each confirmed design, "fixed" keeps the study's gains
MODES = ("auto", "fixed")

#: the tuned gains and their SI units (explorer.physics.transient.model_params.Controller)
GAIN_UNITS = {"K_p": "V/m", "K_I": "V/(m*s)", "K_D": "V*s/m", "filter_coefficient": "1/s"}

_ANTI_WINDUP = ("none", "clamping")


@dataclass(frozen=True)
class Tuning:
    """Section ``[tuning]`` (SI bounds); see :class:`explorer.analysis.control.tuning.TuningSpec` for their
    defaults' reasons."""

    mode: str = "auto"
    K_p: tuple[float, float] = (1e3, 100e3)
    K_I: tuple[float, float] = (20e3, 20e6)
    K_D: tuple[float, float] = (0.5, 100.0)
    filter_coefficient: tuple[float, float] = (300.0, 30e3)
    anti_windup: tuple[str, ...] = ("none", "clamping")
    #: the controller structures searched with the gains ([controller].structure choices); the
    #: two pi variants with dead-band compensation are left out by default (on the paper design
    #: they overshoot 30-40 % and lift a valve at null after motion)
    structures: tuple[str, ...] = ("pid", "pi", "pid+ci", "pi+ci", "pid+dbc", "pid+ci+dbc")
    max_simulations: int = 300
    scan: int = 12
    seed: int = 0
    repeats: int | None = None
    margin: float = 0.1
    every_repeat: bool = True

    @property
    def auto(self) -> bool:
        return self.mode == "auto"

    def spec_kwargs(self) -> dict:
        """Keyword arguments of :class:`explorer.analysis.control.tuning.TuningSpec`."""
        return {
            k: getattr(self, k)
            for k in (
                "K_p",
                "K_I",
                "K_D",
                "filter_coefficient",
                "anti_windup",
                "structures",
                "max_simulations",
                "scan",
                "seed",
                "repeats",
                "margin",
                "every_repeat",
            )
        }


_KEYS = (
    ("mode",)
    + tuple(GAIN_UNITS)
    + ("anti_windup", "structures", "max_simulations", "scan", "seed", "repeats", "margin", "every_repeat")
)


def _whole(v, here: str, lo: int) -> int:
    if not isinstance(v, int) or isinstance(v, bool) or v < lo:
        raise StudyError(f"{here}: {v!r} must be a whole number >= {lo}")
    return v


def parse_tuning(table, where: str) -> Tuning:
    table = check_table(where, "tuning", table, _KEYS)
    kw: dict = {}
    for key, value in table.items():
        here = f"{where} [tuning].{key}"
        if key == "mode":
            if value not in MODES:
                raise StudyError(f"{here}: {value!r} is not allowed; choose 'auto' or 'fixed'")
            kw[key] = value
        elif key in GAIN_UNITS:
            unit = GAIN_UNITS[key]
            if not isinstance(value, dict) or set(value) != {"min", "max"}:
                raise StudyError(f'{here}: {value!r}; write {{ min = "... {unit}", max = "... {unit}" }}')
            lo = parse_quantity(value["min"], unit, f"{here}.min")
            hi = parse_quantity(value["max"], unit, f"{here}.max")
            if not (0 < lo < hi and math.isfinite(hi)):
                raise StudyError(
                    f"{here}: needs 0 < min < max (finite), got min = {lo:g}, max = {hi:g} {unit}"
                )
            kw[key] = (lo, hi)
        elif key == "anti_windup":
            vals = [value] if isinstance(value, str) else value
            if (
                not isinstance(vals, list)
                or not vals
                or any(not isinstance(v, str) or v not in _ANTI_WINDUP for v in vals)
            ):
                raise StudyError(f"{here}: {value!r}; write a list of options from {list(_ANTI_WINDUP)}")
            kw[key] = tuple(dict.fromkeys(vals))
        elif key == "structures":
            vals = [value] if isinstance(value, str) else value
            if (
                not isinstance(vals, list)
                or not vals
                or any(not isinstance(v, str) or v not in STRUCTURES for v in vals)
            ):
                raise StudyError(f"{here}: {value!r}; write a list of structures from {list(STRUCTURES)}")
            kw[key] = tuple(dict.fromkeys(vals))
        elif key == "margin":
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not math.isfinite(value)
                or not 0 <= value < 1
            ):
                raise StudyError(
                    f"{here}: {value!r}; write a fraction in [0, 1), e.g. 0.1 (each bound moved "
                    f"inside by 10 % of its value while tuning; 0: tune onto the bounds)"
                )
            kw[key] = float(value)
        elif key == "every_repeat":
            if not isinstance(value, bool):
                raise StudyError(f"{here}: {value!r} must be true or false")
            kw[key] = value
        elif key == "repeats":
            kw[key] = None if value == "study" else _whole(value, here + ' (or "study")', 1)
        else:
            kw[key] = _whole(value, here, 0 if key == "seed" else 1)
    return Tuning(**kw)


def _dump(t: Tuning) -> dict:
    out: dict = {"mode": t.mode}
    for k, unit in GAIN_UNITS.items():
        lo, hi = getattr(t, k)
        out[k] = {"min": format_quantity(lo, unit), "max": format_quantity(hi, unit)}
    out.update(
        anti_windup=list(t.anti_windup),
        structures=list(t.structures),
        max_simulations=t.max_simulations,
        scan=t.scan,
        seed=t.seed,
        repeats="study" if t.repeats is None else t.repeats,
        margin=t.margin,
        every_repeat=t.every_repeat,
    )
    return out


def _schema() -> dict:
    bound = lambda unit, what: {  # noqa: E731
        "type": "object",
        "additionalProperties": False,
        "required": ["min", "max"],
        "description": what,
        "properties": {"min": quantity_schema(unit), "max": quantity_schema(unit)},
    }
    whole = lambda lo, what: {"type": "integer", "minimum": lo, "description": what}  # noqa: E731
    return {
        "type": "object",
        "title": "[tuning]",
        "additionalProperties": False,
        "description": "per-design PID tuning on the full model (explorer.analysis.control.tuning)",
        "properties": {
            "mode": {
                "enum": list(MODES),
                "default": "auto",
                "description": "auto: each confirmed design tuned; fixed: the [controller] gains",
            },
            "K_p": bound("V/m", "bounds of the proportional gain"),
            "K_I": bound("V/(m*s)", "bounds of the integral gain"),
            "K_D": bound("V*s/m", "bounds of the derivative gain"),
            "filter_coefficient": bound("1/s", "bounds of the derivative filter coefficient N"),
            "anti_windup": {
                "type": "array",
                "items": {"enum": list(_ANTI_WINDUP)},
                "description": "anti-windup options searched",
            },
            "structures": {
                "type": "array",
                "items": {"enum": list(STRUCTURES)},
                "description": "controller structures ([controller].structure) searched with the gains",
            },
            "max_simulations": whole(1, "full-model step tests per design"),
            "scan": whole(1, "first-stage candidates per anti-windup option"),
            "seed": whole(0, "seed of the Sobol scan"),
            "repeats": {"anyOf": [whole(1, "repeats of each step while tuning"), {"const": "study"}]},
            "margin": {
                "type": "number",
                "minimum": 0,
                "exclusiveMaximum": 1,
                "default": 0.1,
                "description": "fraction of each requirement's bound the tuning keeps clear of",
            },
            "every_repeat": {
                "type": "boolean",
                "default": True,
                "description": "score each step requirement on the worst repeat (<metric>_worst), not the last",
            },
        },
    }


SECTION = Section("tuning", lambda t, ctx: parse_tuning(t, ctx.where), Tuning, _dump, _schema)
