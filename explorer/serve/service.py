"""What the page and the endpoints compute, apart from Dash: the study (a file, a results
directory read-only, or TOML text from the page), one design through the simplified model with
its yield, the feasibility map of a slice, and one design's tests in the full model, cached by
the content keys of ``explorer run`` (:func:`explorer.pipeline.tasks.task_key`) in the
workspace's ``cache/`` under its :class:`explorer.core.outdir.OutputLock`.

Every user mistake is an :class:`explorer.core.errors.ExplorerError` with the command line's
one-line message: the page shows it, the endpoints answer it with a 4xx.
"""

from __future__ import annotations

import copy
import json
import math
import threading
import tomllib
from pathlib import Path

import numpy as np

import explorer
from explorer.core.errors import ExplorerError, StudyError, UnitError
from explorer.core.quantities import QUANTITY_OPTIONS, check_plausible_value
from explorer.core.units import DISPLAY_FACTOR as F

__all__ = [
    "Service",
    "StudySource",
    "parse_design",
    "parse_test",
    "study_from_text",
    "EDITABLE",
    "READ_ONLY_MESSAGE",
]

#: the main-stage and operating-point inputs of the design panel: (section, key, display unit, label)
EDITABLE = (
    ("main_stage", "spool_diameter", "mm", "spool diameter D_s"),
    ("main_stage", "slot_width", "mm", "slot width b"),
    ("main_stage", "max_stroke", "mm", "stroke X_max"),
    ("main_stage", "max_velocity", "m/s", "velocity v_max"),
    ("main_stage", "mass", "g", "spool mass M"),
    ("operating_point", "supply_pressure", "bar", "supply p_S"),
    ("operating_point", "tank_pressure", "bar", "tank p_T"),
)

#: the largest TOML text taken from the page or an endpoint [characters]
MAX_STUDY_TEXT = 200_000

READ_ONLY_MESSAGE = (
    "this results directory is open read-only: start explorer serve with a study file to run it"
)

#: design keys of the endpoints -> quantity option (explorer.core.quantities)
_OPTION = {"A_r0": "--Ar0", "d": "--d", "x0": "--x0"}


def _text(value, name: str) -> str:
    if isinstance(value, bool) or value is None:
        raise UnitError(f"{name}: {value!r} is not a quantity")
    if isinstance(value, (int, float)):
        if not math.isfinite(float(value)):
            raise UnitError(f"{name}: {value!r} is not a finite number")
        return repr(float(value))
    if not isinstance(value, str):
        raise UnitError(f"{name}: {value!r} is not a quantity (a number or a string with a unit)")
    if len(value) > 100:
        raise UnitError(f"{name}: a quantity of {len(value)} characters is not a quantity")
    return value


def _quantity(name: str, option: str, value) -> float:
    """The SI value of ``value`` for ``option`` (a bare number in its unit, or with a unit), held
    to the option's plausible range: the command line's rules and messages."""
    q = QUANTITY_OPTIONS[option]
    v = q.parse(_text(value, name), option)
    if not math.isfinite(v):
        raise UnitError(f"{name}: {value!r} is not a finite quantity")
    check_plausible_value(option, v)
    return v


def parse_design(params, catalog=None) -> dict:
    """``{"A_r0", "d", "bender", "x0"}`` (SI; x0 None for the study's rule, or the rule's name)
    from the endpoints' parameters (strings with units or bare numbers in mm², mm, mm)."""
    missing = [k for k in ("A_r0", "d", "bender") if params.get(k) in (None, "")]
    if missing:
        raise UnitError(f"missing {', '.join(missing)}: give A_r0, d and bender (x0 optional)")
    out = {k: _quantity(k, _OPTION[k], params[k]) for k in ("A_r0", "d")}
    bender = params["bender"]
    if not isinstance(bender, str) or len(bender) > 64:
        raise StudyError(f"bender: {str(bender)[:64]!r} is not a bender name")
    if catalog is not None:
        catalog[bender]  # unknown: the catalog's one-line message
    out["bender"] = bender
    x0 = params.get("x0")
    if x0 in (None, ""):
        out["x0"] = None
    elif x0 in ("fail-safe", "minimum"):
        out["x0"] = x0
    else:
        out["x0"] = _quantity("x0", "--x0", x0)
    return out


def parse_test(params) -> dict:
    """``{"step", "sine", "amplitude"}`` (SI) of a simulate request: one of ``step`` [mm] or
    ``sine`` [Hz], and an optional ``amplitude`` [mm]."""
    got = {k: params.get(k) for k in ("step", "sine", "amplitude")}
    if (got["step"] in (None, "")) == (got["sine"] in (None, "")):
        raise UnitError("give one test: step (mm, or with a unit) or sine (Hz)")
    out = {}
    for k, opt in (("step", "--step"), ("sine", "--sine"), ("amplitude", "--amplitude")):
        out[k] = None if got[k] in (None, "") else _quantity(k, opt, got[k])
    return out


def study_from_text(text, where: str = "<page>", base: Path | None = None):
    """A study from TOML text (the page's editor, ``POST /api/runs``): parsed as data, exactly as
    a study file is (:func:`explorer.inputs.study.study_from_dict`); a TOML syntax error is a
    one-line StudyError."""
    if not isinstance(text, str):
        raise StudyError(f"{where}: a study is TOML text")
    if len(text) > MAX_STUDY_TEXT:
        raise StudyError(f"{where}: {len(text)} characters; a study is at most {MAX_STUDY_TEXT}")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{where}: not valid TOML ({exc})") from None
    from explorer.inputs.study import study_from_dict

    return study_from_dict(data, where, base), data


class StudySource:
    """Where the server's study comes from: a study file, a results directory (read-only: its
    ``study.json``), or the paper's study when none is given."""

    def __init__(self, path=None):
        self.read_only = False
        self.results_dir: Path | None = None
        self.base: Path | None = None
        if path is None:
            self.path = None
            self.study = explorer.default_study()
            self.raw: dict = {}
            self.text = ""
            return
        p = Path(path)
        if p.is_dir():
            sj = p / "study.json"
            if not sj.is_file():
                raise StudyError(
                    f"{p}: not a results directory of explorer run (no study.json) nor a study file"
                )
            self.read_only, self.results_dir = True, p
            try:
                doc = json.loads(sj.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise StudyError(f"{sj}: cannot read it ({exc})") from None
            self.raw = doc.get("study_definition") or {}
            self.path = sj
            self.study = explorer.load_study(sj)
            self.text = ""
            return
        self.path = p
        self.base = p.parent
        self.study = explorer.load_study(p)
        try:
            self.text = p.read_text(encoding="utf-8")
            self.raw = tomllib.loads(self.text)
        except (OSError, ValueError):
            self.text, self.raw = "", {}

    def value(self, section: str, key: str, unit: str) -> str:
        """The study's value of ``section.key`` as shown in the panel, in ``unit``."""
        obj = getattr(self.study, section)
        v = getattr(obj, key)
        from explorer.core.units import parse_quantity

        return f"{v / parse_quantity(f'1 {unit}', _si_unit(unit)):.6g} {unit}"

    def with_inputs(self, inputs: dict):
        """The study with the panel's main-stage and operating-point values (``{(section, key):
        text}``); the same study when they are its own."""
        changed = {
            k: v for k, v in inputs.items() if v not in (None, "") and v != self.value(*k, _unit_of(k))
        }
        if not changed:
            return self.study
        return _study_with(self, tuple(sorted((s, k, str(v)) for (s, k), v in changed.items())))


def _unit_of(key) -> str:
    for s, k, unit, _ in EDITABLE:
        if (s, k) == tuple(key):
            return unit
    raise KeyError(key)


def _si_unit(unit: str) -> str:
    return {"mm": "m", "m/s": "m/s", "g": "kg", "bar": "Pa"}[unit]


_STUDY_CACHE: dict = {}
_STUDY_LOCK = threading.Lock()


def _study_with(src: StudySource, changes: tuple):
    key = (id(src), changes)
    with _STUDY_LOCK:
        if key in _STUDY_CACHE:
            return _STUDY_CACHE[key]
    from explorer.inputs.study import resolved_study_json, study_from_dict

    data = (
        copy.deepcopy(src.raw) if src.raw else json.loads(resolved_study_json(src.study))["study_definition"]
    )
    for section, k, text in changes:
        if len(text) > 100:
            raise UnitError(f"[{section}] {k}: a value of {len(text)} characters is not a quantity")
        data.setdefault(section, {})[k] = text
    study = study_from_dict(data, f"{src.study.source} (edited in the page)", src.base)
    with _STUDY_LOCK:
        if len(_STUDY_CACHE) > 64:
            _STUDY_CACHE.clear()
        _STUDY_CACHE[key] = study
    return study


# ---- the simplified model: one design, its yield, the feasibility map of its slice ------------


def _per_study(maxsize: int):
    """Memoise ``fn(study, *args)`` by the study object's identity (a Study holds dicts: it is
    not hashable) and the other arguments; the study is held so that its id stays its own."""

    def wrap(fn):
        memo: dict = {}
        lock = threading.Lock()

        def inner(study, *args):
            key = (id(study), args)
            with lock:
                hit = memo.get(key)
            if hit is not None and hit[0] is study:
                return hit[1]
            value = fn(study, *args)
            with lock:
                if len(memo) >= maxsize:
                    memo.pop(next(iter(memo)))
                memo[key] = (study, value)
            return value

        return inner

    return wrap


@_per_study(16)
def _samples(study):
    from explorer.analysis.robust.tolerances import draw_samples, study_tolerances

    tol = study_tolerances(study)
    benders = list(study.benders)
    return tol, benders, draw_samples(tol, study.stage(), benders)


def design_yield(study, design) -> float:
    """The fraction of valves built to the study's ``[tolerances]`` that meet every constraint
    (:func:`explorer.analysis.robust.tolerances.yield_arrays`, the samples drawn once per study)."""
    from explorer.analysis.robust.tolerances import yield_arrays

    tol, benders, samples = _samples(study)
    names = [b.name for b in benders]
    if design.bender.name in names:
        idx, bl = names.index(design.bender.name), benders
    else:  # a bender of the catalog outside the study's list: its own samples
        from explorer.analysis.robust.tolerances import draw_samples

        idx, bl = 0, [design.bender]
        samples = draw_samples(tol, study.stage(), bl)
    o = yield_arrays(
        study.stage(),
        bl,
        [design.A_r0],
        [design.d],
        [idx],
        [design.x0],
        tol,
        fail_safe=study.fail_safe,
        samples=samples,
        stats=False,
    )
    return float(o["yield"][0])


#: points of the live feasibility map along each axis
MAP_POINTS = 61


def _slice_axis(rng, n: int) -> np.ndarray:
    lo, hi = float(rng.min), float(rng.max)
    if getattr(rng, "scale", "lin") == "log":
        return np.geomspace(lo, hi, n)
    return np.linspace(lo, hi, n)


@_per_study(64)
def _feasibility_slice(study, bender_name: str, x0) -> dict:
    from explorer.analysis.designs.point import design_columns, resolve_x0

    ds = study.design_space
    A = _slice_axis(ds.A_r0, MAP_POINTS)
    d = _slice_axis(ds.d, MAP_POINTS)
    b = study.catalog[bender_name]
    AA, DD = np.meshgrid(A, d)  # rows: d, columns: A_r0
    x0_of_d = np.array([resolve_x0(study, float(di), b, x0) for di in d])
    X0 = np.broadcast_to(x0_of_d[:, None], AA.shape)
    cols = design_columns(
        study.stage(), AA.ravel(), DD.ravel(), [b] * AA.size, X0.ravel(), fail_safe=study.fail_safe
    )
    shape = AA.shape
    return {
        "A_r0_mm2": A * F["mm2"],
        "d_mm": d * F["mm"],
        "feasible": np.asarray(cols["feasible"], dtype=bool).reshape(shape),
        "stroke_margin_um": np.asarray(cols["stroke_margin_um"], dtype=float).reshape(shape),
        "violated": np.asarray(cols["violated"], dtype=object).reshape(shape),
    }


def feasibility_slice(study, bender_name: str, x0=None) -> dict:
    """The feasibility map of the slice through the study's A_r0 × d ranges at one bender and
    x0 (a length [m], a rule's name, or None for the study's rule): axes in mm² and mm,
    ``feasible`` / ``stroke_margin_um`` / ``violated`` arrays (rows: d)."""
    return _feasibility_slice(study, bender_name, x0)


# ---- the service ------------------------------------------------------------------------------


class Service:
    """The server's state: its study source, the workspace (cache and runs) and the jobs."""

    def __init__(self, source: StudySource, workspace: Path, *, backend=None, jobs=None, scheduler=None):
        self.source = source
        self.workspace = Path(workspace)
        self.backend, self.jobs_n, self.scheduler = backend, jobs, scheduler
        self._sim_lock = threading.Lock()
        self.simulations: dict = {}  # id -> state of a Simulate press
        self._next_sim = 0
        from explorer.serve.jobs import JobQueue

        self.jobs = JobQueue(self.workspace / "runs", backend=backend, jobs=jobs, scheduler=scheduler)

    @property
    def study(self):
        return self.source.study

    # -- the simplified model -------------------------------------------------------------------

    def evaluate(self, params, study=None) -> dict:
        """The ``explorer evaluate --json`` object of the design in ``params``."""
        study = self.study if study is None else study
        des = parse_design(params, study.catalog)
        return explorer.evaluate(study, A_r0=des["A_r0"], d=des["d"], bender=des["bender"], x0=des["x0"])

    def live(self, study, A_r0: float, d: float, bender: str, x0) -> dict:
        """Everything the design panel shows of one design: the evaluate record, its yield and
        its slice of the feasibility map (``x0``: a length [m] or None for the study's rule)."""
        check_plausible_value("--Ar0", A_r0)
        check_plausible_value("--d", d)
        check_plausible_value("--x0", x0)
        rec = explorer.evaluate(study, A_r0=A_r0, d=d, bender=bender, x0=x0)
        des = explorer.make_design(study, A_r0=A_r0, d=d, bender=bender, x0=x0)
        try:
            y = design_yield(study, des)
        except ExplorerError:
            y = None
        return {"record": rec, "yield": y, "slice": feasibility_slice(study, bender, x0)}

    # -- the full model -------------------------------------------------------------------------

    def simulate_api(self, body: dict) -> dict:
        """``POST /api/simulate``: the ``explorer simulate --json`` object."""
        from explorer.pipeline.one_design import simulate_record

        if not isinstance(body, dict):
            raise StudyError(
                "the request body is a JSON object: A_r0, d, bender, x0, step or sine, amplitude, tune"
            )
        known = {"A_r0", "d", "bender", "x0", "step", "sine", "amplitude", "tune"}
        extra = sorted(set(body) - known)
        if extra:
            raise StudyError(f"unknown field {extra[0]!r}: the fields are {', '.join(sorted(known))}")
        des = parse_design(body, self.study.catalog)
        test = parse_test(body)
        tune = body.get("tune", False)
        if not isinstance(tune, bool):
            raise StudyError(f"tune: {tune!r} is not true or false")
        out, _res, _des = simulate_record(self.study, des, **test, tune=tune)
        return out

    def start_simulation(self, study, A_r0, d, bender, x0) -> str:
        """Run the design's tests (the study's ``[tests]``) in the full model with its
        controller (tuned when ``[tuning] mode = "auto"``), in a thread; the id of its state."""
        des = explorer.make_design(study, A_r0=A_r0, d=d, bender=bender, x0=x0)
        with self._sim_lock:
            self._next_sim += 1
            sid = f"s{self._next_sim}"
            state = {"status": "running", "done": 0, "total": 0, "stage": "starting", "label": des.label}
            self.simulations[sid] = state
            if len(self.simulations) > 50:
                for k in list(self.simulations)[:-50]:
                    self.simulations.pop(k, None)
        threading.Thread(target=self._simulate, args=(study, des, state), daemon=True).start()
        return sid

    def _simulate(self, study, des, state) -> None:
        from explorer.serve.simulations import run_design_tests

        try:
            state.update(run_design_tests(study, des, self.workspace, state), status="done")
        except ExplorerError as exc:
            state.update(status="failed", error=str(exc))
        except Exception as exc:  # a failure of the model is the press's, never the server's
            state.update(status="failed", error=f"{type(exc).__name__}: {exc}")
