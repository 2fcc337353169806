"""The ``explorer`` command line: the registry of commands, the parser and the exit statuses.

Each command is a module of this package with ``add_arguments(parser)`` and ``run(args) -> int``;
:data:`COMMANDS` names it with its one-line help. Only the module of the command being run is
imported (``explorer --help`` imports none), so a command's imports do not slow the others.
To add a command: a module ``explorer/cli/cmd_<name>.py`` and one line in :data:`COMMANDS`.

A user's mistake (missing file, bad value, unknown bender) exits with status
:data:`EXIT_USER_ERROR` and one line on stderr, never a traceback. Output files are written
atomically (:mod:`explorer.core.io`), only once everything they hold has been computed.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import sys
import warnings

from explorer.core.errors import (
    EXIT_INTERRUPTED,
    EXIT_NO_FEASIBLE_DESIGN,
    EXIT_OK,
    EXIT_SIMULATIONS_FAILED,
    EXIT_USER_ERROR,
    ExplorerError,
    StudyWarning,
)
from explorer.core.interrupt import forget as forget_interrupt
from explorer.core.interrupt import install as install_interrupt

__all__ = [
    "main",
    "build_parser",
    "COMMANDS",
    "EXIT_OK",
    "EXIT_USER_ERROR",
    "EXIT_SIMULATIONS_FAILED",
    "EXIT_NO_FEASIBLE_DESIGN",
    "EXIT_INTERRUPTED",
]

#: command -> (module, one-line help); the module has add_arguments(parser) and run(args)
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("explorer.cli.cmd_run", "sweep, rank and confirm a study; write the outputs"),
    "simulate": ("explorer.cli.cmd_simulate", "one design through the full transient model"),
    "datasheet": (
        "explorer.cli.cmd_datasheet",
        "one design's datasheet (ISO 10770-1 style) from the full model",
    ),
    "evaluate": ("explorer.cli.cmd_evaluate", "one design through the simplified model and the constraints"),
    "maps": ("explorer.cli.cmd_maps", "write the paper's maps and the feasibility map (self-contained HTML)"),
    "catalog": ("explorer.cli.cmd_catalog", "list the ring benders of a catalog"),
    "optimise": ("explorer.cli.cmd_optimise", "exact best design under requirements and the Pareto front"),
    "compare": (
        "explorer.cli.cmd_compare",
        "named designs side by side (simplified model, --simulate: full model)",
    ),
    "schema": ("explorer.cli.cmd_schema", "print the JSON Schema of a study file"),
    "calibrate": ("explorer.cli.cmd_calibrate", "fit the model's open parameters to measured responses"),
    "serve": ("explorer.cli.cmd_serve", "the live design explorer in the browser (needs the serve extra)"),
}

DESCRIPTION = (
    "Piezo pilot-stage design explorer: size the pilot stage of a two-stage servovalve driven by "
    "piezoelectric ring benders (Tamburrano et al., Energies 2020, 13, 2267)."
)


def build_parser(commands=None) -> argparse.ArgumentParser:
    """The parser; the arguments of ``commands`` only (default: every command's)."""
    p = argparse.ArgumentParser(prog="explorer", description=DESCRIPTION)
    sub = p.add_subparsers(dest="command", required=True, metavar="{" + ",".join(COMMANDS) + "}")
    for name, (module, help_) in COMMANDS.items():
        sp = sub.add_parser(name, help=help_, description=help_)
        if commands is None or name in commands:
            mod = importlib.import_module(module)
            mod.add_arguments(sp)
            sp.set_defaults(func=mod.run)
    return p


def _command(argv) -> str | None:
    """The command word of ``argv`` (the top-level parser has no option taking a value)."""
    return next((a for a in argv if not a.startswith("-")), None)


def _one_line_warning(command, message, category, filename, lineno, file=None, line=None) -> None:
    """``explorer COMMAND: warning: ...`` on stderr (a study's implausible value; any other
    warning, e.g. numpy's, by its message and kind only)."""
    text = " ".join(str(message).split())
    if not issubclass(category, StudyWarning):
        text += f" ({category.__name__})"
    print(f"explorer {command}: warning: {text}", file=sys.stderr if file is None else file)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    cmd = _command(argv)
    parser = build_parser([cmd] if cmd in COMMANDS else ())
    args = parser.parse_args(argv)
    install_interrupt()  # Ctrl-C also during a compiled simulation (explorer.core.interrupt)
    try:
        with warnings.catch_warnings():
            # a warning reaches the user as one line, never with a source path and code line
            warnings.showwarning = functools.partial(_one_line_warning, args.command)
            return int(args.func(args) or 0)
    except ExplorerError as exc:
        print(f"explorer {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except BrokenPipeError:  # output piped into head, less...
        sys.stderr.close()
        return EXIT_OK
    except KeyboardInterrupt:
        forget_interrupt()  # handled: a later call in this process (tests, a notebook) runs normally
        print(f"explorer {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
