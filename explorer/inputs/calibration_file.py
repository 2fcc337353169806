"""Calibration files: the measured design, its tests, the measurements and what to fit.

A calibration file is TOML beside its data files (paths relative to it)::

    [design]                      # the prototype that was measured
    A_r0 = "0.1 mm^2"
    d = "1 mm"
    bender = "CMBR08"
    x0 = "0.05793 mm"             # or "fail-safe" / "minimum"; default: the study's x0 rule

    [fit]
    parameters = ["filter_coefficient", "xi"]        # names from the study's unknowns
    bounds = { filter_coefficient = { min = "2000 1/s", max = "12000 1/s" } }   # narrower, optional
    starts = 4                    # the nominal point and starts - 1 seeded Sobol points
    seed = 0
    holdout = ["step_0.7mm"]      # tests left out of the fit and predicted

    [[test]]                      # one table per measured test
    name = "step_0.3mm"
    step = "0.3 mm"               # a step test: hold_time, zero_time, repeats as [tests] (defaults: the study's)
    history = "step_0.3mm.csv"    # optional: a measured time history
    uncertainty = { X_mm = "5 um" }   # the standard uncertainty of each history column fitted

    [[test]]
    name = "sine_50Hz"
    sine = "50 Hz"                # a sine test: amplitude (default the study's), cycles, settling_cycles

    [metrics]
    file = "metrics.csv"          # columns test, metric, value, uncertainty (the metric's display unit)

    [[metric]]                    # or one table per metric, instead of or beside the file
    test = "step_0.3mm"
    metric = "rise_time_ms"
    value = 5.8
    uncertainty = 0.3

A time history is a CSV with a ``t_ms`` column (time from the start of the test) and any of
the columns the tool writes for a simulation (``X_ref_mm``, ``X_mm``, ``x_l_mm``, ``p_l_bar``,
``qv_r_lpm``, ...; see ``explorer.physics.transient.system.FRAME_COLUMNS``). A column is fitted when
``uncertainty`` gives it one; an ``X_ref_mm`` column is checked against the test described.
Everything is validated on load: a mistake names the file, the row and column or the key, the
value and what is allowed.
"""

from __future__ import annotations

import csv
import io
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from explorer.core.errors import StudyError, UnitError
from explorer.core.io import read_text_file
from explorer.core.units import DISPLAY_FACTOR, parse_quantity
from explorer.inputs.catalog import Catalog
from explorer.inputs.study import SINE_METRICS, STEP_METRICS
from explorer.inputs.study._section import check_table, nearest
from explorer.inputs.study.rewrite import study_toml_with
from explorer.inputs.study.tests import REPEAT_SUFFIXES
from explorer.inputs.study.unknowns import study_unknowns
from explorer.physics.transient.benches import SineTest, StepTest
from explorer.physics.transient.system import FRAME_COLUMNS
from explorer.physics.unknowns import Unknown

__all__ = [
    "MetricDatum",
    "HistoryDatum",
    "CalibrationData",
    "CalibrationSpec",
    "study_unknowns",
    "load_calibration",
    "calibration_from_dict",
    "MAX_DATA_BYTES",
    "calibrated_study_toml",
]

#: largest calibration or data file read (a 1 s history at 10 us with ten columns is ~2 MB)
MAX_DATA_BYTES = 32 << 20
#: largest number of rows of one history
MAX_HISTORY_ROWS = 1_000_000
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
_TOP = ("design", "fit", "test", "metrics", "metric")
_DESIGN_KEYS = ("A_r0", "d", "bender", "x0")
_FIT_KEYS = ("parameters", "bounds", "starts", "seed", "holdout", "diff_step", "max_nfev", "profile")
_STEP_KEYS = ("name", "step", "hold_time", "zero_time", "repeats", "history", "uncertainty")
_SINE_KEYS = ("name", "sine", "amplitude", "cycles", "settling_cycles", "history", "uncertainty")
_METRIC_COLUMNS = ("test", "metric", "value", "uncertainty")
#: history column -> SI unit of its values (the display unit is in its name)
_SIGNAL_SI = {"mm": "m", "um": "m", "mps": "m/s", "bar": "Pa", "lpm": "m^3/s", "N": "N", "": "V", "ms": "s"}
_SIGNALS = {col: unit for col, _src, _key, unit in FRAME_COLUMNS if col != "t_ms"}


@dataclass(frozen=True)
class MetricDatum:
    """One measured metric: ``value`` and its standard ``uncertainty`` in the display unit the
    metric's name carries (``rise_time_ms``: ms); ``where`` says where it was read (file, row)."""

    test: str
    metric: str
    value: float
    uncertainty: float
    where: str = ""


@dataclass(frozen=True, eq=False)
class HistoryDatum:
    """One measured signal of one test: ``signal`` a time-history column (``X_mm``), ``t`` [s]
    from the start of the test, ``values`` in the column's display unit, ``uncertainty`` the
    standard uncertainty of each sample in that unit."""

    test: str
    signal: str
    t: np.ndarray
    values: np.ndarray
    uncertainty: float
    where: str = ""

    def __len__(self) -> int:
        return int(self.t.size)


@dataclass(frozen=True, eq=False)
class CalibrationData:
    """The measured tests: ``tests`` name -> StepTest/SineTest (SI), the metrics and the
    histories measured on them."""

    tests: Mapping[str, object]
    metrics: tuple[MetricDatum, ...] = ()
    histories: tuple[HistoryDatum, ...] = ()
    source: str = "<data>"

    def subset(self, names) -> CalibrationData:
        names = set(names)
        return CalibrationData(
            {k: v for k, v in self.tests.items() if k in names},
            tuple(m for m in self.metrics if m.test in names),
            tuple(h for h in self.histories if h.test in names),
            self.source,
        )

    def data_tests(self) -> list[str]:
        """Names of the tests that carry at least one datum, in declaration order."""
        used = {m.test for m in self.metrics} | {h.test for h in self.histories}
        return [n for n in self.tests if n in used]

    @property
    def n_points(self) -> int:
        return len(self.metrics) + sum(len(h) for h in self.histories)


@dataclass(frozen=True, eq=False)
class CalibrationSpec:
    """A parsed calibration file: the design (``A_r0``, ``d`` [SI], ``bender`` name, ``x0`` [m],
    a rule name or None), the parameters to fit (Unknowns with the file's bounds), the fit's
    settings and the measured data."""

    source: str
    design: dict
    parameters: tuple[Unknown, ...]
    data: CalibrationData
    starts: int = 4
    seed: int = 0
    holdout: tuple[str, ...] = ()
    diff_step: float = 0.02
    max_nfev: int = 40
    profile: str = "auto"


def _err(where: str, msg: str) -> StudyError:
    return StudyError(f"{where}: {msg}")


def _int(where: str, v, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise _err(where, f"{v!r}; must be a whole number from {lo} to {hi}")
    return v


def _positive(where: str, v, unit: str) -> float:
    x = parse_quantity(v, unit, where)
    if not x > 0:
        raise _err(where, f"{v!r}; must be > 0")
    return x


def _parse_fit(where: str, table, unknowns: tuple[Unknown, ...]) -> dict:
    t = check_table(where, "fit", table, _FIT_KEYS, list_known=True)
    names = [u.name for u in unknowns]
    params = t.get("parameters")
    if not isinstance(params, list) or not params or not all(isinstance(p, str) for p in params):
        raise _err(
            f"{where} [fit].parameters",
            f"{params!r}; must be a non-empty list of names from: {', '.join(names)}",
        )
    if len(set(params)) != len(params):
        raise _err(f"{where} [fit].parameters", "a name is listed twice")
    by_name = {u.name: u for u in unknowns}
    chosen = []
    for p in params:
        if p not in by_name:
            raise _err(
                f"{where} [fit].parameters",
                f"unknown parameter {p!r}{nearest(p, names)}; allowed: {', '.join(names)}",
            )
        chosen.append(by_name[p])
    bounds = check_table(where, "fit.bounds", t.get("bounds", {}), params, list_known=True)
    out = []
    for u in chosen:
        b = bounds.get(u.name)
        if b is None:
            out.append(u)
            continue
        here = f"{where} [fit.bounds.{u.name}]"
        check_table(here, "", b, ("min", "max"), list_known=True)
        lo = parse_quantity(b["min"], u.unit, f"{here}.min") if "min" in b else u.low
        hi = parse_quantity(b["max"], u.unit, f"{here}.max") if "max" in b else u.high
        if not lo < hi:
            raise _err(here, f"min {lo:g} must be below max {hi:g} {u.unit}".rstrip())
        if u.scale == "log" and lo <= 0:
            raise _err(here, f"min {lo:g} must be > 0 ({u.name} is fitted on a log scale)")
        out.append(Unknown(u.name, u.field, lo, hi, u.unit, u.scale, u.source))
    starts = _int(f"{where} [fit].starts", t.get("starts", 4), 1, 64)
    seed = _int(f"{where} [fit].seed", t.get("seed", 0), 0, 2**32 - 1)
    holdout = t.get("holdout", [])
    if not isinstance(holdout, list) or not all(isinstance(h, str) for h in holdout):
        raise _err(f"{where} [fit].holdout", f"{holdout!r}; must be a list of test names")
    diff_step = t.get("diff_step", 0.02)
    if isinstance(diff_step, bool) or not isinstance(diff_step, (int, float)) or not 1e-4 <= diff_step <= 0.2:
        raise _err(
            f"{where} [fit].diff_step",
            f"{diff_step!r}; must be a number from 1e-4 to 0.2 (a fraction of each parameter's range)",
        )
    max_nfev = _int(f"{where} [fit].max_nfev", t.get("max_nfev", 40), 2, 1000)
    profile = t.get("profile", "auto")
    if profile not in ("auto", "all", "none"):
        raise _err(f"{where} [fit].profile", f"{profile!r}; allowed: 'auto', 'all', 'none'")
    return {
        "parameters": tuple(out),
        "starts": starts,
        "seed": seed,
        "holdout": tuple(holdout),
        "diff_step": float(diff_step),
        "max_nfev": max_nfev,
        "profile": profile,
    }


def _parse_design(where: str, table, catalog: Catalog | None) -> dict:
    t = check_table(where, "design", table, _DESIGN_KEYS, list_known=True)
    for k in ("A_r0", "d", "bender"):
        if k not in t:
            raise _err(
                f"{where} [design]", f"missing key {k!r} (the measured design needs A_r0, d and bender)"
            )
    A_r0 = _positive(f"{where} [design].A_r0", t["A_r0"], "m^2")
    d = _positive(f"{where} [design].d", t["d"], "m")
    bender = t["bender"]
    if not isinstance(bender, str):
        raise _err(f"{where} [design].bender", f"{bender!r}; must be a bender name")
    if catalog is not None and bender not in catalog.names:
        raise _err(
            f"{where} [design].bender",
            f"unknown bender {bender!r}{nearest(bender, catalog.names)}; known: {', '.join(catalog.names)}",
        )
    x0 = t.get("x0")
    if isinstance(x0, str) and x0 in ("fail-safe", "minimum"):
        pass
    elif x0 is not None:
        x0 = parse_quantity(x0, "m", f"{where} [design].x0")
        if x0 < 0:
            raise _err(f"{where} [design].x0", f"{t['x0']!r}; must be >= 0")
    return {"A_r0": A_r0, "d": d, "bender": bender, "x0": x0}


def _parse_test(where: str, t, study, base: Path | None):
    if not isinstance(t, dict):
        raise _err(where, f"each [[test]] must be a table, not {type(t).__name__}")
    kind = "step" if "step" in t else "sine" if "sine" in t else None
    if kind is None or ("step" in t and "sine" in t):
        raise _err(where, "a [[test]] needs exactly one of 'step' (a length) or 'sine' (a frequency)")
    check_table(
        f"{where} (a {kind} test)", "", t, _STEP_KEYS if kind == "step" else _SINE_KEYS, list_known=True
    )
    name = t.get("name")
    if not isinstance(name, str) or not _NAME.match(name):
        raise _err(f"{where}.name", f"{name!r}; a test name is letters, digits, '_', '-', '.' (at most 64)")
    here = f"{where} ({name})"
    spec = study.tests
    stroke = study.main_stage.max_stroke
    if kind == "step":
        step = parse_quantity(t["step"], "m", f"{here}.step")
        if not 0 < abs(step) <= stroke * (1 + 1e-9):
            raise _err(
                f"{here}.step",
                f"{t['step']!r}; must be non-zero and within the spool stroke {stroke * 1e3:g} mm",
            )
        hold = _positive(f"{here}.hold_time", t["hold_time"], "s") if "hold_time" in t else spec.step_hold
        zero = _positive(f"{here}.zero_time", t["zero_time"], "s") if "zero_time" in t else spec.step_zero
        repeats = (
            _int(f"{here}.repeats", t["repeats"], 1, 50)
            if "repeats" in t
            else getattr(spec, "step_repeats", 1)
        )
        test = StepTest(step=step, hold_time=hold, zero_time=zero, repeats=repeats)
    else:
        f = _positive(f"{here}.sine", t["sine"], "Hz")
        if not 0.1 <= f <= 5000:
            raise _err(f"{here}.sine", f"{t['sine']!r}; must be from 0.1 Hz to 5 kHz")
        amp = _positive(f"{here}.amplitude", t["amplitude"], "m") if "amplitude" in t else spec.sine_amplitude
        if amp > stroke * (1 + 1e-9):
            raise _err(
                f"{here}.amplitude",
                f"{t.get('amplitude', amp)!r}; must be within the stroke {stroke * 1e3:g} mm",
            )
        cycles = _int(f"{here}.cycles", t["cycles"], 1, 1000) if "cycles" in t else spec.sine_cycles
        settle = (
            _int(f"{here}.settling_cycles", t["settling_cycles"], 0, 1000)
            if "settling_cycles" in t
            else spec.sine_settling_cycles
        )
        test = SineTest(frequency=f, amplitude=amp, cycles=cycles, settling_cycles=settle)
    histories = []
    if "history" in t:
        histories = _read_history(here, name, test, t["history"], t.get("uncertainty"), base)
    elif "uncertainty" in t:
        raise _err(f"{here}.uncertainty", "is given but the test has no 'history' file")
    return name, test, histories


def _resolve(where: str, value, base: Path | None) -> Path:
    if not isinstance(value, str) or not value:
        raise _err(where, f"{value!r}; must be a file path (relative to the calibration file)")
    p = Path(value)
    return p if p.is_absolute() or base is None else base / p


def _float_cell(where: str, raw: str) -> float:
    try:
        v = float(raw)
    except ValueError:
        raise _err(where, f"{raw[:20]!r} is not a number") from None
    if not math.isfinite(v):
        raise _err(where, f"{raw[:20]!r}; must be finite")
    return v


def _read_history(where: str, name: str, test, value, uncertainty, base: Path | None) -> list[HistoryDatum]:
    path = _resolve(f"{where}.history", value, base)
    text = read_text_file(path, what="history file", limit=MAX_DATA_BYTES)
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise _err(str(path), "empty file; expected a header row with t_ms and signal columns")
    header = [h.strip() for h in rows[0]]
    if len(set(header)) != len(header):
        dup = next(h for h in header if header.count(h) > 1)
        raise _err(str(path), f"column {dup!r} appears twice")
    if "t_ms" not in header:
        raise _err(
            str(path), f"no 't_ms' column (time from the start of the test, ms); columns: {', '.join(header)}"
        )
    for h in header:
        if h != "t_ms" and h not in _SIGNALS:
            raise _err(
                str(path),
                f"unknown column {h!r}{nearest(h, list(_SIGNALS))}; allowed: t_ms and {', '.join(_SIGNALS)}",
            )
    if len(rows) - 1 > MAX_HISTORY_ROWS:
        raise _err(str(path), f"{len(rows) - 1} rows; at most {MAX_HISTORY_ROWS}")
    if len(rows) < 3:
        raise _err(str(path), "needs at least two data rows")
    cols = {h: np.empty(len(rows) - 1) for h in header}
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise _err(f"{path}, row {i}", f"{len(row)} cells; the header has {len(header)}")
        for h, raw in zip(header, row):
            cols[h][i - 2] = _float_cell(f"{path}, row {i}, column {h!r}", raw.strip())
    t = cols["t_ms"] / DISPLAY_FACTOR["ms"]
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        raise _err(f"{path}, row {bad[0] + 3}, column 't_ms'", "time must increase from row to row")
    if t[0] < -1e-12 or t[-1] > test.duration * (1 + 1e-9) + 1e-12:
        raise _err(
            f"{path}, column 't_ms'",
            f"times {t[0] * 1e3:g} to {t[-1] * 1e3:g} ms; the test described "
            f"runs from 0 to {test.duration * 1e3:g} ms",
        )
    if "X_ref_mm" in cols:
        ref = np.asarray(test(t), dtype=float) * DISPLAY_FACTOR["mm"]
        scale = max(float(np.abs(ref).max()), 1e-12)
        # a sampled step may lead or lag its edge by one sample: compare away from the edges
        edges = np.asarray(getattr(test, "breaks", ()), dtype=float)
        dt = float(np.median(np.diff(t)))
        keep = np.ones(t.size, dtype=bool)
        for e in edges:
            keep &= np.abs(t - e) > 1.5 * dt
        dev = np.abs(cols["X_ref_mm"] - ref)[keep]
        if dev.size and dev.max() > 0.01 * scale:
            k = int(np.nonzero(keep)[0][np.argmax(dev)])
            raise _err(
                f"{path}, row {k + 2}, column 'X_ref_mm'",
                f"set point {cols['X_ref_mm'][k]:g} mm at {t[k] * 1e3:g} ms, but the test described "
                f"({name}) demands {ref[k]:g} mm: the file does not belong to this test",
            )
    if uncertainty is None:
        raise _err(
            f"{where}.uncertainty",
            "missing: give the standard uncertainty of each column to fit, e.g. "
            'uncertainty = { X_mm = "5 um" }',
        )
    signals = [h for h in header if h not in ("t_ms", "X_ref_mm")]  # the history's signal columns
    check_table(f"{where}.uncertainty", "", uncertainty, signals, list_known=True)
    if not uncertainty:
        raise _err(f"{where}.uncertainty", "empty: name at least one column to fit")
    out = []
    for col, u in uncertainty.items():
        disp = _SIGNALS[col]
        si = parse_quantity(u, _SIGNAL_SI[disp], f"{where}.uncertainty.{col}") if isinstance(u, str) else None
        if si is None:
            raise _err(f"{where}.uncertainty.{col}", f'{u!r}; write it with a unit, e.g. "5 um"')
        sigma = si * DISPLAY_FACTOR[disp]
        if not sigma > 0:
            raise _err(f"{where}.uncertainty.{col}", f"{u!r}; must be > 0")
        out.append(HistoryDatum(name, col, t, cols[col], float(sigma), where=str(path)))
    return out


def _metric_rows(where: str, rows, tests: dict) -> list[MetricDatum]:
    out = []
    for i, (here, r) in enumerate(rows):
        test, metric = r.get("test"), r.get("metric")
        if test not in tests:
            raise _err(
                here, f"test {test!r}{nearest(str(test), list(tests))}; declared tests: {', '.join(tests)}"
            )
        known = (
            STEP_METRICS + tuple(m + s for m in STEP_METRICS for s in REPEAT_SUFFIXES)
            if tests[test].kind == "step"
            else SINE_METRICS
        )
        if metric not in known:
            raise _err(
                here,
                f"metric {metric!r} is not one a {tests[test].kind} test reports"
                f"{nearest(str(metric), known)}; known: {', '.join(known)}",
            )
        vals = []
        for k in ("value", "uncertainty"):
            v = r.get(k)
            if isinstance(v, str):
                v = _float_cell(f"{here}, column {k!r}", v.strip())
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise _err(here, f"{k} {v!r}; must be a finite number in the metric's unit")
            vals.append(float(v))
        if not vals[1] > 0:
            raise _err(here, f"uncertainty {vals[1]!r}; must be > 0 (a standard uncertainty)")
        out.append(MetricDatum(test, metric, vals[0], vals[1], where=here))
    return out


def _read_metrics_file(where: str, table, base: Path | None, tests: dict) -> list[MetricDatum]:
    check_table(where, "metrics", table, ("file",), list_known=True)
    path = _resolve(f"{where} [metrics].file", table.get("file"), base)
    text = read_text_file(path, what="metrics file", limit=MAX_DATA_BYTES)
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise _err(str(path), f"empty file; expected a header {', '.join(_METRIC_COLUMNS)}")
    header = [h.strip() for h in rows[0]]
    for c in _METRIC_COLUMNS:
        if c not in header:
            raise _err(
                str(path),
                f"missing column {c!r}; columns must be {', '.join(_METRIC_COLUMNS)} "
                "(and an optional 'note')",
            )
    for h in header:
        if h not in _METRIC_COLUMNS + ("note",):
            raise _err(
                str(path),
                f"unknown column {h!r}{nearest(h, _METRIC_COLUMNS)}; allowed: "
                f"{', '.join(_METRIC_COLUMNS)}, note",
            )
    body = []
    for i, row in enumerate(rows[1:], start=2):
        if not any(c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise _err(f"{path}, row {i}", f"{len(row)} cells; the header has {len(header)}")
        body.append((f"{path}, row {i}", {h: c.strip() for h, c in zip(header, row)}))
    return _metric_rows(where, body, tests)


def calibration_from_dict(
    data: dict,
    study,
    where: str = "<dict>",
    base: Path | None = None,
    unknowns: tuple[Unknown, ...] | None = None,
    params: Sequence[str] | None = None,
) -> CalibrationSpec:
    """Parse the tables of a calibration file (see the module docstring) against ``study``.

    ``params`` (names, e.g. the command line's ``--params``) replaces the file's ``[fit]
    parameters`` before any check counts them: a name the file lists keeps its ``[fit].bounds``,
    another takes the study's range."""
    check_table(where, "", data, _TOP, list_known=True)
    unknowns = tuple(unknowns if unknowns is not None else study_unknowns(study))
    if "design" not in data:
        raise _err(where, "missing [design] (the measured design: A_r0, d, bender)")
    if "fit" not in data:
        raise _err(where, "missing [fit] (parameters = [...] to fit)")
    design = _parse_design(where, data["design"], getattr(study, "catalog", None))
    fitspec = _parse_fit(where, data["fit"], unknowns)
    if params is not None:
        fitspec["parameters"] = _chosen_parameters(params, fitspec["parameters"], unknowns)
    tests_t = data.get("test", [])
    if not isinstance(tests_t, list) or not tests_t:
        raise _err(where, "no [[test]]: declare each measured test (name and step or sine)")
    tests, histories = {}, []
    for i, t in enumerate(tests_t, start=1):
        name, test, hist = _parse_test(f"{where} [[test]] #{i}", t, study, base)
        if name in tests:
            raise _err(f"{where} [[test]] #{i}.name", f"{name!r} is declared twice")
        tests[name] = test
        histories += hist
    metrics = []
    if "metrics" in data:
        metrics += _read_metrics_file(where, data["metrics"], base, tests)
    inline = data.get("metric", [])
    if not isinstance(inline, list):
        raise _err(f"{where} [[metric]]", "must be an array of tables")
    rows = []
    for i, r in enumerate(inline, start=1):
        here = f"{where} [[metric]] #{i}"
        check_table(here, "", r, _METRIC_COLUMNS + ("note",), list_known=True)
        rows.append((here, r))
    metrics += _metric_rows(where, rows, tests)
    seen = set()
    for m in metrics:
        if (m.test, m.metric) in seen:
            raise _err(m.where, f"{m.metric} of {m.test} is given twice")
        seen.add((m.test, m.metric))
    if not metrics and not histories:
        raise _err(where, "no measurement: give a [metrics] file, [[metric]] tables or a history per test")
    cdata = CalibrationData(tests, tuple(metrics), tuple(histories), source=where)
    bad = [h for h in fitspec["holdout"] if h not in tests]
    if bad:
        raise _err(
            f"{where} [fit].holdout", f"{bad[0]!r} is not a declared test; declared: {', '.join(tests)}"
        )
    used = cdata.data_tests()
    if not [n for n in used if n not in fitspec["holdout"]]:
        raise _err(f"{where} [fit].holdout", "leaves no measured test to fit")
    n_fit = sum(1 for m in metrics if m.test not in fitspec["holdout"]) + sum(
        len(h) for h in histories if h.test not in fitspec["holdout"]
    )
    if n_fit < len(fitspec["parameters"]):
        raise _err(
            f"{where} [fit].parameters" if params is None else "--params",
            f"{len(fitspec['parameters'])} parameters but only {n_fit} data "
            "points to fit them: fit fewer or measure more",
        )
    return CalibrationSpec(source=where, design=design, data=cdata, **fitspec)


def _chosen_parameters(params, listed, unknowns) -> tuple[Unknown, ...]:
    """The Unknowns named by ``params``: the file's (with its bounds) where it lists the name,
    else the study's; a clear error for a name that is neither, or one given twice."""
    params = list(params)
    if not params:
        raise StudyError("--params: give at least one parameter name")
    if len(set(params)) != len(params):
        raise StudyError(f"--params {','.join(params)}: a name is given twice")
    by_name = {u.name: u for u in listed}
    pool = {u.name: u for u in unknowns}
    names = list(pool)
    for n in params:
        if n not in by_name and n not in pool:
            raise StudyError(
                f"--params: unknown parameter {n!r}{nearest(n, names)}; allowed: {', '.join(names)}"
            )
    return tuple(by_name.get(n) or pool[n] for n in params)


def load_calibration(path, study, params: Sequence[str] | None = None) -> CalibrationSpec:
    """Read and check a calibration file (TOML) against ``study``; ``params``: the parameters to
    fit instead of the file's ``[fit] parameters`` (:func:`calibration_from_dict`)."""
    p = Path(path)
    text = read_text_file(p, what="calibration file", limit=MAX_DATA_BYTES)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{p}: not valid TOML: {exc}") from None
    except RecursionError:
        raise StudyError(f"{p}: not valid TOML: nested too deeply") from None
    try:
        return calibration_from_dict(data, study, where=str(p), base=p.parent, params=params)
    except UnitError:
        raise
    except RecursionError:
        raise StudyError(f"{p}: nested too deeply") from None


def calibrated_study_toml(
    original_text: str,
    values: dict,
    unknowns,
    name: str | None = None,
    base: Path | None = None,
    undetermined=(),
) -> str:
    """The study file ``original_text`` (TOML) with each fitted value [SI] written into the key its
    Unknown names (``[controller] filter_coefficient = "5832 1/s"``), comments and layout kept,
    ``[study] name`` set to ``name`` when given, and a relative ``[design_space] catalog`` made
    absolute from ``base`` (:func:`explorer.inputs.study.rewrite.study_toml_with`). ``undetermined``
    names fitted parameters the data did not determine: they are not written (the study keeps
    its value) and a comment at the top says so."""
    by_name = {u.name: u for u in unknowns}
    out = {}
    for vname, v in values.items():
        u = by_name[vname]
        out[(u.section, u.attribute)] = (
            f"{float(v):.6g} {u.unit}".strip() if u.unit else float(f"{float(v):.6g}")
        )
    header = (
        "calibration: not determined by the data, kept at the study's value: " + ", ".join(undetermined)
        if undetermined
        else None
    )
    return study_toml_with(original_text, out, name=name, base=base, header=header, tag="calibrated")
