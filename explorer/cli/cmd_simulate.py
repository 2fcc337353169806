"""``explorer simulate STUDY --Ar0 … --d … --bender … (--step MM | --sine HZ)``: one design
through the full transient model."""

from __future__ import annotations

from explorer.analysis.designs.full_model import design_system
from explorer.cli.common import (
    controller_line,
    controller_used,
    design_arguments,
    fixed_gains_note,
    say,
    tune_argument,
)
from explorer.cli.options import quantity_type
from explorer.cli.plausible import check_plausible
from explorer.core.errors import EXIT_OK, EXIT_SIMULATIONS_FAILED
from explorer.core.io import dumps
from explorer.core.outdir import OutputError, check_output_file
from explorer.inputs.study import load_study
from explorer.pipeline.one_design import simulate_record
from explorer.plots.time_histories import write_time_history_html


def add_arguments(m) -> None:
    design_arguments(m)
    g = m.add_mutually_exclusive_group(required=True)
    g.add_argument("--step", type=quantity_type("--step"), help="step demand 0 -> STEP -> 0 [mm], or 500um")
    g.add_argument("--sine", type=quantity_type("--sine"), help='sine demand frequency [Hz], or "0.05 kHz"')
    m.add_argument(
        "--amplitude",
        type=quantity_type("--amplitude"),
        help="sine amplitude [mm], or 300um (default: the study's [tests] sine_amplitude)",
    )
    m.add_argument("--json", action="store_true", help="print one JSON object")
    m.add_argument("--plot", help="write the time histories to this self-contained HTML file")
    tune_argument(m)


def design_of(args) -> dict:
    """The design of the command's arguments (SI: explorer.cli.options)."""
    return {"A_r0": args.Ar0, "d": args.d, "bender": args.bender, "x0": args.x0}


def design_and_system(args):
    """The study, design, simplified record and full-model system of the command's arguments."""
    study = load_study(args.study)
    des, rec, system = design_system(study, design_of(args))
    return study, des, rec, system


def with_controller(study, system, args, tune_option: bool = True):
    """(system, controller record, note): ``--tune`` tunes the design's PID as explorer run does
    (:func:`explorer.tune`); otherwise the study's [controller] gains, with the note when the
    study's [tuning] mode is "auto" (run would have tuned them)."""
    if getattr(args, "tune", False):
        from explorer.pipeline.design_dynamics import tune  # the tuner's imports only when asked for

        system = tune(study, design_of(args)).attrs["system"]
        return system, controller_used(system.controller, "tuned"), None
    return system, controller_used(system.controller, "fixed"), fixed_gains_note(study, tune_option)


def run(args) -> int:
    check_plausible(args)  # values given with a unit too (--d "1e-300 mm")
    study = load_study(args.study)
    out, res, des = simulate_record(
        study,
        design_of(args),
        step=args.step,
        sine=args.sine if args.step is None else None,
        amplitude=args.amplitude,
        tune=bool(getattr(args, "tune", False)),
        before_run=(lambda: check_output_file(args.plot, "--plot")) if args.plot else None,
    )
    test_kind = "step" if args.step is not None else "sine"
    if args.plot:
        try:
            write_time_history_html(res, args.plot, title=f"{des.label}: {test_kind} test")
        except OSError as exc:  # e.g. a directory that cannot hold files (/proc), a full disk
            raise OutputError(f"--plot {args.plot}: cannot write the file ({exc.strerror or exc})") from None
    if args.json:
        print(dumps(out))
    else:
        print(f"{des.label}, {test_kind} test: {'success' if res.success else 'FAILED'} ({res.message})")
        controller, note = out["controller"], out["controller_note"]
        say(f"{controller_line(controller)}, structure {out['controller_structure']}")
        if note:
            say(note)
        for k, v in res.metrics.items():
            print(f"  {k:<24} {v:.6g}" if isinstance(v, float) else f"  {k:<24} {v}")
        if args.plot:
            print(f"plot: {args.plot}")
    return EXIT_OK if res.success else EXIT_SIMULATIONS_FAILED
