"""Section ``[execution]``: where the full-model simulations run.

backend = "loky" | "serial" | "dask", jobs = 2, scheduler = "tcp://host:8786",
min_parallel = 64 (fewer simulations to run go serial under loky)
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from explorer.core.errors import StudyError
from explorer.inputs.study._section import Section, dataclass_to_dict, nearest

__all__ = [
    "Execution",
    "parse_execution",
    "BACKENDS",
    "SECTION",
    "FROM_STUDY",
    "check_scheduler",
    "resolve_scheduler",
]

#: where simulations can run
BACKENDS = ("loky", "serial", "dask")


@dataclass(frozen=True)
class Execution:
    """Where the simulations run."""

    backend: str = "loky"
    jobs: int = 2
    scheduler: str | None = None
    #: fewer simulations than this to run go serial in this process under "loky": starting two
    #: workers costs about 1.2 s here, a simulation about 17 ms (benchmarks/bench_pipeline.py)
    min_parallel: int = 64


def parse_execution(table, where: str) -> Execution:
    if not isinstance(table, dict):
        raise StudyError(f"{where} [execution] must be a table")
    kw = {}
    for key, value in table.items():
        here = f"{where} [execution].{key}"
        if key == "backend":
            if value not in ("loky", "serial", "dask"):
                raise StudyError(f"{here}: {value!r} is not allowed; choose 'loky', 'serial' or 'dask'")
        elif key == "jobs":
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise StudyError(f"{here}: {value!r} must be a whole number >= 1")
        elif key == "scheduler":
            value = check_scheduler(value, here)
        elif key == "min_parallel":
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise StudyError(f"{here}: {value!r} must be a whole number >= 0")
        else:
            raise StudyError(
                f"{where} [execution]: unknown key {key!r}"
                f"{nearest(key, ('backend', 'jobs', 'scheduler', 'min_parallel'))}"
            )
        kw[key] = value
    if kw.get("scheduler") is not None:
        if kw.setdefault("backend", "dask") != "dask":  # it was silently ignored
            raise StudyError(
                f"{where} [execution].scheduler: a scheduler is used only with backend = 'dask' "
                f"(the study says backend = {kw['backend']!r}); remove one of the two"
            )
    return Execution(**kw)


#: the command-line value that confirms the study's own scheduler (``--scheduler from-study``)
FROM_STUDY = "from-study"
#: dask's comm protocols that reach a scheduler over the network
_ADDRESS = re.compile(
    r"(tcp|tls|ws|wss|ucx)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9][A-Za-z0-9.-]{0,252})(?::(\d{1,5}))?/?"
)


def check_scheduler(value, here: str) -> str:
    """``value`` as a dask scheduler address (``tcp://host:port``), or a StudyError naming ``here``."""
    example = "an address such as 'tcp://10.0.0.5:8786'"
    if not isinstance(value, str) or not value:
        raise StudyError(f"{here}: {value!r} must be {example}")
    m = _ADDRESS.fullmatch(value)
    if m is None or (m.group(3) is not None and not 1 <= int(m.group(3)) <= 65535):
        shown = repr(value) if len(value) <= 80 else repr(value[:80]) + "..."
        raise StudyError(
            f"{here}: {shown} is not a scheduler address; write {example} "
            "(tcp, tls, ws, wss or ucx; port 1-65535)"
        )
    return value


def resolve_scheduler(given: str | None, execution: Execution, where: str) -> str | None:
    """The scheduler a run may connect to.

    dask's protocol exchanges pickled code, so a scheduler address in a study file (which may
    come from anyone) is used only when the command line confirms it: ``given`` is the
    command line's (or the API caller's) value, an address or :data:`FROM_STUDY`.
    """
    if given == FROM_STUDY:
        if execution.scheduler is None:
            raise StudyError(f"--scheduler {FROM_STUDY}: {where} has no [execution].scheduler")
        return execution.scheduler
    if given is not None:
        return check_scheduler(given, "--scheduler")
    if execution.scheduler is not None:
        raise StudyError(
            f"{where} [execution].scheduler = {execution.scheduler!r}: a study file's scheduler is "
            f"used only when the command line confirms it (--scheduler {FROM_STUDY}), because "
            "dask runs pickled code: connect only to a scheduler you trust"
        )
    return None


def _schema() -> dict:
    return {
        "type": "object",
        "title": "[execution]",
        "additionalProperties": False,
        "properties": {
            "backend": {"enum": list(BACKENDS), "default": "loky"},
            "jobs": {"type": "integer", "minimum": 1, "default": 2},
            "scheduler": {
                "type": "string",
                "minLength": 1,
                "description": "dask scheduler, e.g. tcp://10.0.0.5:8786",
            },
            "min_parallel": {"type": "integer", "minimum": 0, "default": 64},
        },
    }


SECTION = Section(
    "execution", lambda t, ctx: parse_execution(t, ctx.where), Execution, dataclass_to_dict, _schema
)
