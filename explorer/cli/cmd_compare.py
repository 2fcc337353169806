"""``explorer compare STUDY [--design "name: A_r0=0.1 mm^2, d=1 mm, bender=CMBR08"]... [--simulate]``:
named designs side by side (one column each): the simplified model's quantities and margins and,
with ``--simulate``, the full model's metrics of the study's ``[tests]``. Without ``--design``
the study's ``[[reference_designs]]`` are compared."""

from __future__ import annotations

from explorer.cli.common import controller_line, controller_used, fixed_gains_note, say
from explorer.core.errors import EXIT_OK, EXIT_SIMULATIONS_FAILED
from explorer.core.io import dumps
from explorer.inputs.study import load_study
from explorer.pipeline.side_by_side import COMPARE_ROWS, compare

#: full-model metrics shown by --simulate (those present, for every test of the study)
METRIC_ROWS = (
    "rise_time_ms",
    "overshoot_pct",
    "settling_time_ms",
    "steady_state_error_um",
    "hold_ripple_um",
    "q_null_lpm",
    "phase_lag_deg",
    "amplitude_ratio_db",
)


def add_arguments(p) -> None:
    p.add_argument("study", help="study file (TOML)")
    p.add_argument(
        "--design",
        action="append",
        default=[],
        metavar="SPEC",
        help='a named design, "name: A_r0=0.1 mm^2, d=1 mm, bender=CMBR08[, x0=58 um]" (bare numbers: '
        "mm^2, mm); repeat for each design; default: the study's [[reference_designs]]",
    )
    p.add_argument(
        "--simulate", action="store_true", help="also the full model's metrics of the study's [tests]"
    )
    p.add_argument("--json", action="store_true", help="print a JSON list, one object per design")


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def run(args) -> int:
    study = load_study(args.study)
    table = compare(study, args.design or None, simulate=args.simulate)
    # the full model runs with the study's [controller] gains, for every design (no tuning here)
    controller = controller_used(study.controller, "fixed") if args.simulate else None
    note = fixed_gains_note(study, tune_option=False) if args.simulate else None
    if args.json:
        records = table.to_dict(orient="records")
        if args.simulate:
            for r in records:
                r["controller"], r["controller_note"] = controller, note
        print(dumps(records))
    else:
        rows = [c for c in COMPARE_ROWS if c in table.columns]
        if args.simulate:
            rows += [c for c in table.columns if c.split("_at_")[0] in METRIC_ROWS and "_at_" in c]
            rows += ["success", "failures"]
        names = [str(n) for n in table["name"]]
        width = max(len(r) for r in rows)
        col_w = [max(12, len(n)) for n in names]
        print(f"study {study.name!r} ({study.source}): {len(names)} designs")
        print(f"{'':<{width}}  " + "  ".join(f"{n:>{w}}" for n, w in zip(names, col_w)))
        for r in rows:
            print(f"{r:<{width}}  " + "  ".join(f"{_cell(v):>{w}}" for v, w in zip(table[r], col_w)))
        if args.simulate:
            say(controller_line(controller) + " (every design)")
            if note:
                say(note)
    if args.simulate and not table["success"].all():
        return EXIT_SIMULATIONS_FAILED
    return EXIT_OK
