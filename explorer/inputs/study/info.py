"""Section ``[study]``: the study's name (a directory name for its results) and description."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from explorer.core.errors import StudyError
from explorer.inputs.study._section import ParseContext, Section, check_table

__all__ = ["Info", "parse_info", "SECTION"]

#: a study name is used as a directory name
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
#: a directory name stays well below the 255 bytes of a file-system name component
MAX_NAME = 100


@dataclass(frozen=True)
class Info:
    name: str = "study"
    description: str = ""


def parse_info(table, ctx: ParseContext) -> Info:
    where = ctx.where
    info_t = check_table(where, "study", table, ("name", "description"))
    for k in info_t:
        if not isinstance(info_t[k], str):
            raise StudyError(f"{where} [study].{k}: {info_t[k]!r} must be a string")
    default_name = Path(where).stem if where not in ("<dict>", "<defaults>") else "study"
    info = Info(info_t.get("name", default_name), info_t.get("description", ""))
    if not NAME.fullmatch(info.name) or len(info.name) > MAX_NAME:  # fullmatch: "paper\n" is no name
        shown = (
            repr(info.name)
            if len(info.name) <= 60
            else repr(info.name[:60]) + f"... ({len(info.name)} characters)"
        )
        raise StudyError(
            f"{where} [study].name: {shown}; the name is a directory name: letters, digits, "
            f"'_', '-', '.', not starting with '.' or '-', at most {MAX_NAME} characters"
        )
    return info


def _schema() -> dict:
    return {
        "type": "object",
        "title": "[study]",
        "additionalProperties": False,
        "properties": {
            "name": {
                "type": "string",
                "pattern": f"^{NAME.pattern}$",
                "maxLength": MAX_NAME,
                "description": "study name, used as the results directory name",
            },
            "description": {"type": "string"},
        },
    }


SECTION = Section(
    "study", parse_info, Info, lambda i: {"name": i.name, "description": i.description}, _schema
)
