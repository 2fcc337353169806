"""What several commands share: the design arguments and the table printer."""

from __future__ import annotations

import argparse
import sys
import textwrap

from explorer.cli.options import quantity_type
from explorer.core.columns import DESIGN_CORE_COLUMNS
from explorer.pipeline.one_design import GAINS_SHOWN, controller_used, fixed_gains_note

__all__ = [
    "design_arguments",
    "print_table",
    "say",
    "SUMMARY_COLUMNS",
    "CONFIRMED_COLUMNS",
    "CONSOLE_WIDTH",
    "tune_argument",
    "controller_used",
    "controller_line",
    "fixed_gains_note",
]

SUMMARY_COLUMNS = [
    "rank",
    "pareto_rank",
    *DESIGN_CORE_COLUMNS,
]

CONFIRMED_COLUMNS = [
    "confirmed_status",
    "rank",
    "source",
    "bender",
    "A_r0_mm2",
    "d_mm",
    "x0_mm",
    "qvr_max_lpm",
    "stroke_margin_um",
    "rise_time_ms_at_1mm",
    "overshoot_pct_at_1mm",
    "q_null_lpm_at_1mm",
    "phase_lag_deg_at_50Hz",
    "failed_requirements",
]


def design_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The study and the design of one ``evaluate`` or ``simulate``: ``args.Ar0``, ``args.d`` and
    ``args.x0`` come back in SI (:mod:`explorer.cli.options`)."""
    p.add_argument("study", help="study file (TOML)")
    # quantities: a bare number in the unit shown, or with its unit ("0.2 mm^2", 800um); SI values
    p.add_argument(
        "--Ar0",
        type=quantity_type("--Ar0"),
        required=True,
        help='fixed-orifice area [mm^2], or with a unit: "0.2 mm^2"',
    )
    p.add_argument("--d", type=quantity_type("--d"), required=True, help="nozzle diameter [mm], or 800um")
    p.add_argument("--bender", required=True, help="catalog bender, e.g. CMBR08")
    p.add_argument(
        "--x0",
        type=quantity_type("--x0"),
        help="pre-compression [mm], or 58um (default: the study's x0 rule)",
    )
    return p


#: width of the console summary [characters]
CONSOLE_WIDTH = 120


def say(text: str, file=None, width: int = CONSOLE_WIDTH) -> None:
    """Print ``text`` wrapped to ``width`` columns (continuation lines indented by two) on ``file``
    (default: the current ``sys.stdout``)."""
    file = sys.stdout if file is None else file
    for line in str(text).splitlines() or [""]:
        print(
            textwrap.fill(line, width, subsequent_indent="  ", break_on_hyphens=False, break_long_words=False)
            if len(line) > width
            else line,
            file=file,
        )


def print_table(frame, columns, file=None, width: int = CONSOLE_WIDTH) -> None:
    """A pandas table on the terminal (the columns of ``columns`` it has), 4 significant digits,
    at most ``width`` characters wide: the columns wrap into blocks, and long text columns
    (``failed_requirements``) follow the table as one wrapped line per row."""
    file = sys.stdout if file is None else file
    cols = [c for c in columns if c in frame.columns]
    long_text = [
        c
        for c in cols
        if frame[c].dtype.kind not in "biufcb"
        and len(frame)
        and frame[c].map(lambda v: len(v) if isinstance(v, str) else 0).max() > 30
    ]
    short = [c for c in cols if c not in long_text]
    # pandas wraps the columns into blocks, a block line ending in " \": one less for it
    text = frame[short].to_string(index=False, float_format=lambda v: f"{v:.4g}", line_width=width - 1)
    print(text, file=file)
    key = "rank" if "rank" in frame.columns else None
    for c in long_text:
        for i, (_, row) in enumerate(frame.iterrows()):
            value = row[c]
            if isinstance(value, str) and value:
                say(f"{c} of {'rank ' + str(row[key]) if key else 'row ' + str(i + 1)}: {value}", file, width)


# ---- the controller a command simulates with ------------------------------------------------------

#: the gains shown (explorer.pipeline.one_design: the record the serve endpoints share)
_GAINS = GAINS_SHOWN


def tune_argument(p: argparse.ArgumentParser) -> None:
    """``--tune``: the design's own PID, tuned as ``explorer run`` tunes it."""
    p.add_argument(
        "--tune",
        action="store_true",
        help='tune this design\'s PID first, as explorer run does with [tuning] mode = "auto" '
        "(the study's [tuning]; up to its max_simulations short full-model runs), instead of "
        "the study's fixed [controller] gains",
    )


def controller_line(info: dict) -> str:
    """One console line: ``controller (fixed: the study's [controller]): K_p 9 V/mm, ...``."""
    what = "tuned for this design" if info["source"] == "tuned" else "fixed: the study's [controller]"
    gains = ", ".join(
        f"{'N' if field == 'filter_coefficient' else field} {info[key]:.4g} {unit}"
        for key, field, _f, unit in _GAINS
    )
    return f"controller ({what}): {gains}, anti-windup {info['anti_windup']}"
