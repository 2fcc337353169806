"""``explorer datasheet STUDY --Ar0 … --d … --bender … [--x0 …] [--out DIR]``: the datasheet of one
design from the full model, in the manner of ISO 10770-1. Writes DIR/datasheet.html,
DIR/datasheet.json, DIR/frequency_response.csv and one CSV per curve; prints the headline table."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from explorer.cli.cmd_simulate import design_and_system, with_controller
from explorer.cli.common import controller_line, design_arguments, say, tune_argument
from explorer.cli.plausible import check_plausible
from explorer.core.errors import EXIT_OK, EXIT_SIMULATIONS_FAILED, StudyError
from explorer.core.io import dumps
from explorer.core.outdir import OutputLock
from explorer.inputs.study.datasheet import DatasheetSettings
from explorer.pipeline.datasheets import write_design_datasheet


def _numbers(text: str, option: str) -> tuple:
    try:
        out = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise StudyError(f"{option} {text!r}: give comma-separated numbers, e.g. 5,25,90") from None
    if not out or any(not v > 0 for v in out):
        raise StudyError(f"{option} {text!r}: every value must be > 0")
    return out


def add_arguments(m) -> None:
    design_arguments(m)
    m.add_argument("--out", default=None, help="output directory (default: results/<study name>_datasheet)")
    m.add_argument(
        "--amplitudes",
        help="sine amplitudes, %% of the stroke, comma-separated (default: the "
        "study's [datasheet] or 5,25,90)",
    )
    m.add_argument(
        "--frequencies",
        help="frequency grid [Hz], comma-separated (default: the study's "
        "[datasheet] or 14 log-spaced from 5 to 500 Hz)",
    )
    m.add_argument(
        "--backend",
        choices=("serial", "loky", "dask"),
        help="where the simulations run (default: the study's [execution])",
    )
    m.add_argument("--jobs", type=int, help="workers (default: the study's [execution])")
    m.add_argument("--json", action="store_true", help="print the JSON summary instead of the table")
    tune_argument(m)


def run(args) -> int:
    check_plausible(args, ("--Ar0", "--d", "--x0"))  # values given with a unit too, as explorer evaluate
    study, des, rec, system = design_and_system(args)
    settings = study.datasheet or DatasheetSettings()
    spec = settings.spec
    if args.amplitudes:
        amps = _numbers(args.amplitudes, "--amplitudes")
        if any(a > 100 for a in amps):
            raise StudyError(f"--amplitudes {args.amplitudes!r}: amplitudes are % of the stroke, at most 100")
        spec = dataclasses.replace(
            spec, amplitudes_pct=amps, sensitivity_amplitude_pct=None, fit_amplitude_pct=None
        )
    if args.frequencies:
        spec = dataclasses.replace(spec, frequencies_Hz=_numbers(args.frequencies, "--frequencies"))
    if args.jobs is not None and args.jobs < 1:
        raise StudyError(f"--jobs {args.jobs}: give a whole number >= 1")
    settings = dataclasses.replace(settings, spec=spec)
    out = Path(args.out) if args.out else Path("results") / f"{study.name}_datasheet"
    with OutputLock(out, command=f"explorer datasheet {args.study}") as lock:
        lock.remove_stale_temps(("cache", "histories"))
        system, controller, note = with_controller(study, system, args)
        ds, paths = write_design_datasheet(
            study,
            system,
            out,
            name=des.label,
            settings=settings,
            backend=args.backend,
            jobs=args.jobs,
            controller={**controller, "note": note},
        )
    if args.json:
        print(dumps(ds.summary))
    else:
        print(
            f"datasheet of {des.label} ({ds.n_simulations} simulations, {ds.simulated_s:.3g} s simulated, "
            f"{ds.summary.get('computed', 0)} computed now)"
        )
        say(controller_line(controller))
        if note:
            say(note)
        print(ds.headline.to_string(index=False, float_format=lambda v: f"{v:.4g}", na_rep="–"))
        for name in ("datasheet.html", "datasheet.json", "frequency_response.csv"):
            print(f"{name}: {paths[name]}")
        for f in ds.failures:
            print(f"FAILED: {f}")
    return EXIT_OK if not ds.failures else EXIT_SIMULATIONS_FAILED
