"""Study definition files: TOML (or the resolved JSON this tool writes), parsed and checked.

A study names a main stage, an operating point, an oil, a design space, what to rank, the
full-model tests and requirements, where simulations run and what to optimise. Quantities are
strings with units (``"7 mm"``, ``"210 bar"``, ``"0.1 mm^2"``), checked for dimension; every
key not given takes the paper's value; an unknown key is an error naming the nearest known one.

This package is the only place that reads study tables. One module per section (see
``studies/paper.toml`` for an example)::

    [study]            info.py          name, description
    [main_stage], [operating_point], [oil], [constraints], [pilot], [amplifier], [controller],
    [solver]           model.py         the model's parameter dataclasses (field metadata = keys)
    [design_space]     design_space.py  A_r0, d, x0 ranges, benders, catalog
    [ranking]          ranking.py       top_k, keep
    [tests]            tests.py         the full-model tests, the metrics each reports
    [requirements]     requirements.py  bounds on those metrics
    [execution]        execution.py     backend, jobs, scheduler, min_parallel
    [optimise]         optimise.py      objective, points, solver, requirements
    [search]           search.py        the closed-loop search: budget, round size, surrogate

To add a section: a module here with its frozen dataclass and a :class:`Section`
(parse/default/dump/schema/check), then one field on :class:`Study` declared with
``section(SPEC)``. Parsing, :meth:`Study.resolved`, :meth:`Study.content_hash` and the JSON
Schema (``explorer schema``) pick it up from the fields.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from explorer.core.errors import ExplorerError, StudyError
from explorer.core.io import dumps, read_text_file
from explorer.inputs.catalog import Catalog, load_catalog
from explorer.inputs.study._section import ParseContext, Section, nearest, parse_dataclass_section, section
from explorer.inputs.study.datasheet import SECTION as DATASHEET
from explorer.inputs.study.datasheet import DatasheetSettings
from explorer.inputs.study.design_space import MAX_AXIS, MAX_POINTS, X0_RULES, DesignSpace, Range, parse_range
from explorer.inputs.study.design_space import SECTION as DESIGN_SPACE
from explorer.inputs.study.execution import SECTION as EXECUTION
from explorer.inputs.study.execution import Execution, parse_execution
from explorer.inputs.study.info import SECTION as INFO
from explorer.inputs.study.info import Info
from explorer.inputs.study.model import (
    AMPLIFIER,
    CONSTRAINTS,
    CONTROLLER,
    MAIN_STAGE,
    OIL,
    OPERATING_POINT,
    PILOT,
    SECTION_CLASSES,
    SOLVER,
)
from explorer.inputs.study.optimise import SECTION as OPTIMISE
from explorer.inputs.study.optimise import OptimiseSpec, parse_optimise_section
from explorer.inputs.study.ranking import SECTION as RANKING
from explorer.inputs.study.ranking import Ranking
from explorer.inputs.study.reference_designs import SECTION as REFERENCE_DESIGNS
from explorer.inputs.study.reference_designs import ReferenceDesign
from explorer.inputs.study.requirements import SECTION as REQUIREMENTS
from explorer.inputs.study.requirements import Requirement, Requirements, parse_requirements
from explorer.inputs.study.search import SECTION as SEARCH
from explorer.inputs.study.search import Search
from explorer.inputs.study.tests import SECTION as TESTS
from explorer.inputs.study.tests import SINE_METRICS, STEP_METRICS, TestsSpec, parse_tests
from explorer.inputs.study.tolerances import SECTION as TOLERANCES
from explorer.inputs.study.tolerances import Tolerances
from explorer.inputs.study.tuning import SECTION as TUNING
from explorer.inputs.study.tuning import Tuning
from explorer.inputs.study.unknowns import SECTION as UNKNOWNS
from explorer.inputs.study.unknowns import UnknownsSpec
from explorer.physics.constraints import Constraints, Stage, remnant_voltage
from explorer.physics.params import MainStage, Oil, OperatingPoint
from explorer.physics.transient.model_params import Amplifier, Controller, Pilot, Solver

__all__ = [
    "Study",
    "Range",
    "DesignSpace",
    "Ranking",
    "Info",
    "TestsSpec",
    "Requirement",
    "Requirements",
    "Execution",
    "OptimiseSpec",
    "Search",
    "Section",
    "ParseContext",
    "load_study",
    "study_from_dict",
    "default_study",
    "study_sections",
    "study_schema",
    "resolved_study_json",
    "parse_dataclass_section",
    "parse_tests",
    "parse_requirements",
    "parse_execution",
    "parse_optimise_section",
    "parse_range",
    "X0_RULES",
    "SECTION_CLASSES",
    "STEP_METRICS",
    "SINE_METRICS",
    "MAX_AXIS",
    "MAX_POINTS",
]

#: sections the simplified model reads directly (the rest are listed in ``Study.sections``)
_CORE = ("info", "main_stage", "operating_point", "oil", "constraints", "design_space", "ranking")


@dataclass(frozen=True)
class Study:
    """A parsed study: every section filled in (SI inside). One field per section, in file order."""

    info: Info = section(INFO)
    main_stage: MainStage = section(MAIN_STAGE)
    operating_point: OperatingPoint = section(OPERATING_POINT)
    oil: Oil = section(OIL)
    constraints: Constraints = section(CONSTRAINTS)
    design_space: DesignSpace = section(DESIGN_SPACE)
    ranking: Ranking = section(RANKING)
    pilot: Pilot = section(PILOT)
    amplifier: Amplifier = section(AMPLIFIER)
    controller: Controller = section(CONTROLLER)
    solver: Solver = section(SOLVER)
    tests: TestsSpec = section(TESTS)
    requirements: Requirements = section(REQUIREMENTS)
    execution: Execution = section(EXECUTION)
    optimise: OptimiseSpec | None = section(OPTIMISE)
    datasheet: DatasheetSettings | None = section(DATASHEET)
    tolerances: Tolerances = section(TOLERANCES)
    reference_designs: tuple[ReferenceDesign, ...] = section(REFERENCE_DESIGNS)
    tuning: Tuning = section(TUNING)
    unknowns: UnknownsSpec = section(UNKNOWNS)
    search: Search = section(SEARCH)
    catalog: Catalog = field(default_factory=load_catalog)
    source: str = "<defaults>"

    @property
    def name(self) -> str:
        return self.info.name

    @property
    def sections(self) -> dict:
        """The sections beyond the simplified model's, name -> value (an optional section such as
        ``optimise`` only when the study has it)."""
        return {
            name: getattr(self, name)
            for name, _ in study_sections()
            if name not in _CORE and getattr(self, name) is not None
        }

    @property
    def benders(self) -> Catalog:
        """The catalog benders the design space names."""
        return self.catalog.select(self.design_space.benders)

    @property
    def fail_safe(self) -> bool:
        """Whether eq (34) is a constraint: the study's choice, else true for the fail-safe x0 rule
        and for a free x0 (whose lower bound it then is)."""
        if self.constraints.fail_safe is not None:
            return self.constraints.fail_safe
        return self.design_space.x0_rule in ("fail-safe", "free")

    @property
    def roughness(self) -> float:
        return self.pilot.r

    def stage(self, V_swing: float | None = None) -> Stage:
        """The simplified model's inputs. Its hysteresis remnant at null follows this study's
        full-model sections, so that both models describe one valve: eq (24) with ``[pilot]``'s
        Bouc-Wen coefficients (none with ``hysteresis = false``) after ``[tests] step_repeats``
        drives to ``V_swing`` [V], by default the largest voltage the loop can command,
        min(V_max, K_a u_max) (a bound: a design's own tests drive less, and the full model
        measures how much, ``V_amp_max_V``); the bore limit as ``[pilot]`` sets it."""
        pl, amp = self.pilot, self.amplifier
        bound = min(amp.V_max, amp.K_a * self.controller.u_max)
        swing = bound if V_swing is None else min(float(V_swing), bound)
        rem = (
            remnant_voltage(
                pl.bw_alpha * pl.bw_dv, pl.bw_beta, pl.bw_delta, swing, int(self.tests.step_repeats)
            )
            if pl.hysteresis
            else 0.0
        )
        return Stage(
            self.main_stage,
            self.operating_point,
            self.oil,
            self.roughness,
            self.constraints.fail_safe_factor,
            remnant_voltage=rem,
            bore_exponent=pl.bore_exponent if pl.bore_limit else 0.0,
        )

    def replace(self, **kw) -> Study:
        """A copy with sections replaced, checked as a study file is.

        Each keyword names a section by its field (``main_stage``, ``design_space``, ``tests``,
        ``reference_designs``, ...; also ``catalog``, ``source``) and gives either

        * a dict of the section's keys as in a study file, quantities as strings with units
          (``replace(main_stage={"spool_diameter": "9 mm"})``): the keys given replace the study's,
          the others keep the study's values, and the section is parsed and checked as the file's
          would be, with the cross-section checks (a list of such dicts for ``reference_designs``);
        * or the section's own value (a :class:`DesignSpace`, a :class:`TestsSpec`, ...), used as it is.

        ``sections={...}`` replaces the non-core sections at once (one left out takes its default:
        an optional one is dropped).

        Raises
        ------
        StudyError
            An unknown field, a key or value the section does not allow (the message names the
            section, the key and what is allowed), or a value of another kind (a string, a number).
        """
        if "sections" in kw:
            given = kw.pop("sections")
            for name, spec in study_sections():
                if name not in _CORE:
                    kw.setdefault(name, given[name] if name in given else spec.default())
        specs = dict(study_sections())
        for name in kw:
            if name not in specs and name not in ("catalog", "source"):
                raise StudyError(
                    f"Study.replace: unknown field {name!r}{nearest(name, [*specs, 'catalog', 'source'])}"
                )
        tables = {k: v for k, v in kw.items() if k in specs and _is_table(v)}
        if tables:
            data = self.resolved()
            for name, value in tables.items():
                key = specs[name].name
                if isinstance(value, dict):
                    data[key] = {**(data.get(key) if isinstance(data.get(key), dict) else {}), **value}
                else:
                    data[key] = [dict(v) for v in value]
            src = Path(self.source)
            parsed = study_from_dict(
                data, f"{self.source} (Study.replace)", src.parent if src.exists() else None
            )
            kw.update({name: getattr(parsed, name) for name in tables})
        for name, value in kw.items():
            if name in tables or name not in specs or value is None:
                continue
            current = getattr(self, name)
            expected = type(current) if current is not None else None
            if expected is not None and not isinstance(value, expected):
                raise StudyError(
                    f"Study.replace: {name}={value!r} is a {type(value).__name__}; give a dict of "
                    f"the [{specs[name].name}] keys (quantities with units) or a {expected.__name__}"
                )
        return dataclasses.replace(self, **kw)

    # ---- resolved form -------------------------------------------------------------------
    def resolved(self) -> dict:
        """Every value, defaults filled in, as a dict the loader reads back (SI unit strings)."""
        out: dict[str, Any] = {}
        for name, spec in study_sections():
            value = getattr(self, name)
            if value is not None:
                out[spec.name] = spec.dump(value)
        out["design_space"]["benders"] = list(self.benders.names)
        return out

    def content_hash(self) -> str:
        """sha256 of the resolved study and of the benders' data (not of the file's wording)."""
        payload = {"study": self.resolved(), "benders": [dataclasses.asdict(b) for b in self.benders]}
        text = json.dumps(payload, sort_keys=True, separators=(",", ":"), default=repr)
        return hashlib.sha256(text.encode()).hexdigest()


def _is_table(value) -> bool:
    """A section given as file content: a dict, or a list of dicts (an array of tables)."""
    return isinstance(value, dict) or (
        isinstance(value, (list, tuple)) and len(value) > 0 and all(isinstance(v, dict) for v in value)
    )


def resolved_study_json(study: Study, requirements=None) -> str:
    """``study.json`` of a run: the content hash, the source and every value of the study (the
    loader reads it back); with ``requirements`` (those in force, defaults included) also
    ``effective_requirements``."""
    out = {"hash": study.content_hash(), "source": study.source, "study_definition": study.resolved()}
    if requirements is not None:
        out["effective_requirements"] = [r.to_record() for r in requirements]
    return dumps(out)


def study_sections() -> list[tuple[str, Section]]:
    """(Study field name, Section) of every section, in file order."""
    return [(f.name, f.metadata["section"]) for f in dataclasses.fields(Study) if "section" in f.metadata]


# ---- parsing ------------------------------------------------------------------------------


def study_from_dict(data: dict, where: str = "<dict>", base: Path | None = None) -> Study:
    """Parse a study given as a dict (the content of a TOML or resolved-JSON file)."""
    if not isinstance(data, dict):
        raise StudyError(f"{where}: a study is a table of sections")
    specs = study_sections()
    known = {spec.name for _, spec in specs}
    for key in data:
        if key not in known:
            raise StudyError(f"{where}: unknown section [{key}]{nearest(key, known)}")
    ctx = ParseContext(where, base, data)
    kw: dict[str, Any] = {"source": where}
    for name, spec in specs:
        if spec.name in data:
            kw[name] = _guarded(where, spec.name, spec.parse, data[spec.name], ctx)
        elif spec.default() is not None:  # absent: its defaults, through the parser (file-dependent ones)
            kw[name] = _guarded(where, spec.name, spec.parse, {}, ctx)
    if "catalog" in ctx.extras:
        kw["catalog"] = ctx.extras["catalog"]
    study = Study(**kw)
    for _, spec in specs:
        if spec.check is not None:
            _guarded(where, spec.name, spec.check, study, where)
    return study


def _guarded(where: str, section: str, fn, *args):
    """``fn(*args)`` of a section's parser or check, with any exception a value of the wrong
    type can raise in it (``[] in OBJECTIVES``: TypeError) turned into one StudyError line naming
    the file and the section: a study file is data from anyone, never a traceback."""
    try:
        return fn(*args)
    except ExplorerError:
        raise
    except (
        TypeError,
        ValueError,
        KeyError,
        AttributeError,
        IndexError,
        ArithmeticError,
        RecursionError,
    ) as exc:
        why = "".join(ch if ch.isprintable() else "?" for ch in str(exc))[:160]
        raise StudyError(
            f"{where} [{section}]: a value of the wrong type or form ({type(exc).__name__}: {why}); "
            "`explorer schema` gives every key's type"
        ) from None


def load_study(path) -> Study:
    """Read and check a study file (``.toml``, or the ``study.json`` a run writes).

    Raises
    ------
    StudyError
        Missing file, TOML syntax, unknown section or key, bad value or unit; the message names
        the file, the section and key, the value and what is allowed.
    CatalogError
        Unknown bender, or a bad catalog file named by the study.
    """
    p = Path(path)
    # a regular UTF-8 file (BOM accepted) of bounded size: never a FIFO, device or /proc file
    text = read_text_file(p, name=str(path), limit=MAX_STUDY_BYTES, what="study file", error=StudyError)
    kind = "JSON" if p.suffix.lower() == ".json" else "TOML"
    try:
        if kind == "JSON":
            data = json.loads(text)
            data = data.get("study_definition", data) if isinstance(data, dict) else data
        else:
            data = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise StudyError(f"{path}: not valid {kind}: {exc}") from None
    except RecursionError:  # tomllib and json recurse once per nesting level
        raise StudyError(
            f"{path}: not a study: arrays or tables nested too deeply "
            f"(a study nests at most {MAX_STUDY_DEPTH} levels)"
        ) from None
    if _depth(data) > MAX_STUDY_DEPTH:
        raise StudyError(
            f"{path}: not a study: arrays or tables nested more than {MAX_STUDY_DEPTH} levels deep"
        )
    if not data:  # an empty file would silently be the paper's whole study
        raise StudyError(
            f"{path}: no table: a study needs at least [main_stage]; the paper's study is studies/paper.toml"
        )
    return study_from_dict(data, str(path), p.resolve().parent)


#: a study file is a few kB; a resolved study.json about 10 kB
MAX_STUDY_BYTES = 4 << 20
#: sections hold tables of values, ranges and lists: 4 levels; more is not a study
MAX_STUDY_DEPTH = 16


def _depth(data) -> int:
    """Nesting depth of parsed TOML/JSON data (iterative: no recursion limit)."""
    deepest, stack = 0, [(data, 1)]
    while stack:
        node, d = stack.pop()
        if isinstance(node, dict):
            node = list(node.values())
        if isinstance(node, list):
            deepest = max(deepest, d)
            if d <= MAX_STUDY_DEPTH:
                stack.extend((v, d + 1) for v in node)
    return deepest


def default_study() -> Study:
    """The paper's study with every default."""
    return study_from_dict({}, "<defaults>")


# ---- JSON Schema --------------------------------------------------------------------------

SCHEMA_ID = "https://github.com/piezo-pilot-explorer/schema/study.schema.json"


def study_schema() -> dict:
    """JSON Schema (draft 2020-12) of a study file, from the sections' own definitions: editors
    (taplo / Even Better TOML) validate and complete study files with it."""
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_ID,
        "title": "piezo pilot-stage explorer study",
        "description": "A study file of the explorer (TOML). Quantities are strings with a unit.",
        "type": "object",
        "additionalProperties": False,
        "properties": {spec.name: spec.schema() for _, spec in study_sections()},
    }
