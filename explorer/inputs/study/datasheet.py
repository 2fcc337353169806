"""Section ``[datasheet]``: the virtual test bench (optional; ``explorer run`` writes
a datasheet only when the study has this table).

    [datasheet]
    designs = "recommended"          # or "confirmed" (every confirmed design)
    amplitudes = [5, 25, 90]         # % of the stroke X_max (ISO 10770-1's 5, 25, 90 %)
    bias = "auto"                    # or a number, % of stroke ("auto": mid-stroke up to 50 %)
    f_min = "5 Hz"
    f_max = "500 Hz"
    n_frequencies = 14               # logarithmic grid, trimmed where the lag passes 180 deg
    frequencies = [5, 50, 200]       # Hz, an explicit grid instead of f_min/f_max/n
    refine = 3                       # points added inside each -3 dB / -90 deg bracket
    cycles = 2
    settling_cycles = 2
    steps = [25, 50, 75, 100]        # % of stroke
    step_repeats = 2
    sweep_time = "2 s"               # flow curve: one sweep from -X_max to +X_max
    leakage_positions = [-100, -50, 0, 50, 100]   # % of stroke
    supply_factors = [0.7, 1.0, 1.3]
    [datasheet.reference]            # a commercial valve's figures, printed side by side
    name = "..."; source = "..."; rise_time_ms = 7.0; pilot_leakage_lpm = 0.6; supply_pressure_bar = 210.0

Without ``[datasheet.reference]`` the figures the paper quotes for the Moog series 30 valve
are shown (:data:`REFERENCE_MOOG_SERIES_30`); ``reference = false`` shows none.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from explorer.core.errors import StudyError
from explorer.core.units import parse_quantity
from explorer.inputs.study._section import Section, nearest

__all__ = ["DatasheetSpec", "DatasheetSettings", "REFERENCE_MOOG_SERIES_30", "parse_datasheet", "SECTION"]

#: The commercial valve the paper compares its design with, with the figures it quotes:
#: Tamburrano et al., Energies 2020, 13, 2267 (Part II), Sect. 5 and the conclusions: a Moog
#: series 30 nozzle-flapper servovalve, pilot leakage about 0.6 L/min at 210 bar and a rise
#: time of 7 ms (the paper's figures, quoted from the manufacturer's catalogue; not measured
#: here). Keys as the datasheet's JSON summary.
REFERENCE_MOOG_SERIES_30 = {
    "name": "Moog series 30 nozzle-flapper (as quoted in Tamburrano et al. 2020, Part II)",
    "source": "Tamburrano, Plummer, De Palma, Distaso, Amirante, Energies 2020, 13(9), 2267, Sect. 5: "
    "pilot leakage about 0.6 L/min at 210 bar, rise time 7 ms, quoted from Moog's catalogue",
    "supply_pressure_bar": 210.0,
    "pilot_leakage_lpm": 0.6,
    "rise_time_ms": 7.0,
}

_REFERENCE_NUMBERS = (
    "supply_pressure_bar",
    "pilot_leakage_lpm",
    "rise_time_ms",
    "f_minus90deg_Hz",
    "f_minus3dB_Hz",
    "hysteresis_pct",
    "threshold_pct",
    "rated_flow_lpm",
)


@dataclass(frozen=True)
class DatasheetSpec:
    """What the datasheet measures (percentages of the stroke X_max; frequencies in Hz).

    amplitudes_pct: sine amplitudes of the frequency response; bias_pct: "auto" (mid-stroke for
    amplitudes up to half the stroke, null above: :func:`explorer.physics.transient.freqresp.default_bias`)
    or a number; f_min_Hz, f_max_Hz, n_frequencies: the logarithmic grid; frequencies_Hz: an
    explicit grid instead; refine: points added inside each -3 dB / -90 deg bracket; cycles,
    settling_cycles: of each sine point; steps_pct, step_repeats: the step family;
    sweep_time_s: one flow-curve sweep from -X_max to +X_max (2 s: 1 mm/s for a 1 mm stroke,
    slow enough that the loop changes little with a slower sweep, see docs/datasheet.md);
    leakage_positions_pct: held positions of the leakage curve; supply_factors: the supply
    pressures of the sensitivity, multiples of the study's; sensitivity_amplitude_pct and
    fit_amplitude_pct: the response of the sensitivity's -90 deg frequency and of the
    transfer-function fit (default: the smallest amplitude).
    """

    amplitudes_pct: tuple = (5.0, 25.0, 90.0)
    bias_pct: object = "auto"
    f_min_Hz: float = 5.0
    f_max_Hz: float = 500.0
    n_frequencies: int = 14
    frequencies_Hz: tuple | None = None
    refine: int = 3
    cycles: int = 2
    settling_cycles: int = 2
    steps_pct: tuple = (25.0, 50.0, 75.0, 100.0)
    step_repeats: int = 2
    sweep_time_s: float = 2.0
    leakage_positions_pct: tuple = (
        -100.0,
        -75.0,
        -50.0,
        -25.0,
        -10.0,
        -5.0,
        0.0,
        5.0,
        10.0,
        25.0,
        50.0,
        75.0,
        100.0,
    )
    supply_factors: tuple = (0.7, 1.0, 1.3)
    sensitivity_amplitude_pct: float | None = None
    fit_amplitude_pct: float | None = None

    @property
    def small_amplitude_pct(self) -> float:
        return float(min(self.amplitudes_pct))


@dataclass(frozen=True)
class DatasheetSettings:
    """The ``[datasheet]`` table: which designs, what to measure, the reference valve."""

    designs: str = "recommended"
    spec: DatasheetSpec = field(default_factory=DatasheetSpec)
    reference: dict | None = field(default_factory=lambda: dict(REFERENCE_MOOG_SERIES_30))


#: TOML key -> (DatasheetSpec field, kind)
_KEYS = {
    "amplitudes": ("amplitudes_pct", "pct_list_pos"),
    "bias": ("bias_pct", "bias"),
    "f_min": ("f_min_Hz", "Hz"),
    "f_max": ("f_max_Hz", "Hz"),
    "n_frequencies": ("n_frequencies", "int2"),
    "frequencies": ("frequencies_Hz", "Hz_list"),
    "refine": ("refine", "int0"),
    "cycles": ("cycles", "int1"),
    "settling_cycles": ("settling_cycles", "int0"),
    "steps": ("steps_pct", "pct_list_pos"),
    "step_repeats": ("step_repeats", "int1"),
    "sweep_time": ("sweep_time_s", "s"),
    "leakage_positions": ("leakage_positions_pct", "pct_list"),
    "supply_factors": ("supply_factors", "factor_list"),
    "sensitivity_amplitude": ("sensitivity_amplitude_pct", "pct_pos"),
    "fit_amplitude": ("fit_amplitude_pct", "pct_pos"),
}


def _number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _value(kind, value, here):
    if kind in ("pct_list_pos", "pct_list", "factor_list", "Hz_list"):
        if not isinstance(value, list) or not value:
            raise StudyError(f"{here}: {value!r} must be a non-empty list of numbers")
        out = []
        for v in value:
            if kind == "Hz_list" and isinstance(v, str):
                v = parse_quantity(v, "Hz", here)
            if not _number(v):
                raise StudyError(f"{here}: {v!r} in the list must be a finite number")
            if kind == "pct_list" and not -100.0 <= v <= 100.0:
                raise StudyError(f"{here}: {v!r} must be within -100 and 100 (% of the stroke)")
            if kind == "pct_list_pos" and not 0.0 < v <= 100.0:
                raise StudyError(f"{here}: {v!r} must be > 0 and <= 100 (% of the stroke)")
            if kind in ("factor_list", "Hz_list") and not v > 0:
                raise StudyError(f"{here}: {v!r} must be > 0")
            out.append(float(v))
        if kind == "factor_list" and 1.0 not in out:
            raise StudyError(f"{here}: {value!r} must contain 1 (the study's own supply pressure)")
        return tuple(out)
    if kind == "bias":
        if value == "auto":
            return value
        if not _number(value) or not 0.0 <= value < 100.0:
            raise StudyError(
                f'{here}: {value!r} must be "auto" or a number from 0 to below 100 (% of the stroke)'
            )
        return float(value)
    if kind in ("Hz", "s"):
        v = parse_quantity(value, kind, here)
        if not v > 0:
            raise StudyError(f"{here}: {value!r} must be > 0")
        return v
    if kind == "pct_pos":
        if not _number(value) or not 0.0 < value <= 100.0:
            raise StudyError(f"{here}: {value!r} must be > 0 and <= 100 (% of the stroke)")
        return float(value)
    low = {"int0": 0, "int1": 1, "int2": 2}[kind]
    if not isinstance(value, int) or isinstance(value, bool) or value < low:
        raise StudyError(f"{here}: {value!r} must be a whole number >= {low}")
    return value


def parse_datasheet(table, where: str) -> DatasheetSettings:
    if not isinstance(table, dict):
        raise StudyError(f"{where} [datasheet] must be a table")
    kw, designs, reference = {}, "recommended", dict(REFERENCE_MOOG_SERIES_30)
    for key, value in table.items():
        here = f"{where} [datasheet].{key}"
        if key == "designs":
            if value not in ("recommended", "confirmed"):
                raise StudyError(f"{here}: {value!r} is not allowed; choose 'recommended' or 'confirmed'")
            designs = value
        elif key == "reference":
            reference = _reference(value, here)
        elif key in _KEYS:
            name, kind = _KEYS[key]
            kw[name] = _value(kind, value, here)
        else:
            raise StudyError(
                f"{where} [datasheet]: unknown key {key!r}{nearest(key, [*_KEYS, 'designs', 'reference'])}"
            )
    spec = DatasheetSpec(**kw)
    if spec.f_min_Hz >= spec.f_max_Hz:
        raise StudyError(
            f"{where} [datasheet]: f_min ({spec.f_min_Hz:g} Hz) must be below f_max ({spec.f_max_Hz:g} Hz)"
        )
    for name in ("sensitivity_amplitude_pct", "fit_amplitude_pct"):
        v = getattr(spec, name)
        if v is not None and v not in spec.amplitudes_pct:
            raise StudyError(
                f"{where} [datasheet].{name.removesuffix('_pct')}: {v:g} must be one of the amplitudes "
                f"{list(spec.amplitudes_pct)}"
            )
    return DatasheetSettings(designs, spec, reference)


def _reference(value, here):
    if value is False:
        return None
    if not isinstance(value, dict):
        raise StudyError(f"{here} must be a table of a reference valve's figures, or false")
    out = {}
    for k, v in value.items():
        if k in ("name", "source"):
            if not isinstance(v, str):
                raise StudyError(f"{here}.{k}: {v!r} must be a string")
        elif k in _REFERENCE_NUMBERS:
            if not _number(v):
                raise StudyError(f"{here}.{k}: {v!r} must be a finite number")
            v = float(v)
        else:
            raise StudyError(
                f"{here}: unknown key {k!r}{nearest(k, ('name', 'source', *_REFERENCE_NUMBERS))}"
            )
        out[k] = v
    return out


def _dump(s: DatasheetSettings) -> dict:
    inverse = {name: key for key, (name, _kind) in _KEYS.items()}
    out: dict = {"designs": s.designs}
    for f in fields(DatasheetSpec):
        v = getattr(s.spec, f.name)
        if v is None:
            continue
        key = inverse[f.name]
        if f.name in ("f_min_Hz", "f_max_Hz"):
            v = f"{v!r} Hz"
        elif f.name == "sweep_time_s":
            v = f"{v!r} s"
        elif isinstance(v, tuple):
            v = list(v)
        out[key] = v
    out["reference"] = False if s.reference is None else dict(s.reference)
    return out


def _schema() -> dict:
    num_list = {"type": "array", "items": {"type": "number"}, "minItems": 1}
    props = {
        "designs": {"enum": ["recommended", "confirmed"], "default": "recommended"},
        "bias": {"anyOf": [{"const": "auto"}, {"type": "number", "minimum": 0, "exclusiveMaximum": 100}]},
        "f_min": {"type": "string", "description": 'e.g. "5 Hz"'},
        "f_max": {"type": "string", "description": 'e.g. "500 Hz"'},
        "sweep_time": {"type": "string", "description": 'e.g. "2 s"'},
        "frequencies": {"type": "array", "items": {"type": ["number", "string"]}, "minItems": 1},
        "reference": {
            "anyOf": [
                {"const": False},
                {
                    "type": "object",
                    "additionalProperties": False,
                    "properties": {
                        **{k: {"type": "string"} for k in ("name", "source")},
                        **{k: {"type": "number"} for k in _REFERENCE_NUMBERS},
                    },
                },
            ]
        },
    }
    for key in ("amplitudes", "steps", "leakage_positions", "supply_factors"):
        props[key] = num_list
    for key in ("n_frequencies", "refine", "cycles", "settling_cycles", "step_repeats"):
        props[key] = {"type": "integer", "minimum": 0}
    for key in ("sensitivity_amplitude", "fit_amplitude"):
        props[key] = {"type": "number", "exclusiveMinimum": 0, "maximum": 100}
    return {"type": "object", "title": "[datasheet]", "additionalProperties": False, "properties": props}


SECTION = Section("datasheet", lambda t, ctx: parse_datasheet(t, ctx.where), lambda: None, _dump, _schema)
