"""The ``explorer`` command line (argument parsing and printing only): one module per command,
registered in :data:`explorer.cli.commands.COMMANDS`."""

from __future__ import annotations

import importlib

from explorer.cli.commands import COMMANDS, build_parser, main
from explorer.core.io import dumps, write_bytes_atomic, write_csv_atomic, write_text_atomic

__all__ = [
    "main",
    "build_parser",
    "COMMANDS",
    "dumps",
    "write_bytes_atomic",
    "write_text_atomic",
    "write_csv_atomic",
    "resolved_study_json",
]


def __getattr__(name):
    # served on first use: the study parser imports the model's parameter classes, which
    # `explorer --help` does not need
    if name == "resolved_study_json":
        return importlib.import_module("explorer.inputs.study").resolved_study_json
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
