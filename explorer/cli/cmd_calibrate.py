"""``explorer calibrate STUDY --data CAL.toml [--out DIR]``: fit the full model's open parameters
to a prototype's measured responses; say how well the data determine them; predict held-out
tests; re-check the consequences; write a calibrated study every other command reads."""

from __future__ import annotations

import sys
from pathlib import Path

from explorer.analysis.calibration.fitting import calibrate
from explorer.core.errors import EXIT_OK, StudyError
from explorer.core.io import dumps, read_text_file, write_csv_atomic, write_text_atomic
from explorer.core.outdir import OutputLock
from explorer.inputs.calibration_file import calibrated_study_toml, load_calibration
from explorer.inputs.study import load_study
from explorer.plots.calibration_page import write_calibration_html


def add_arguments(p) -> None:
    p.add_argument("study", help="study file (TOML, or a run's study.json)")
    p.add_argument(
        "--data", required=True, help="calibration file (TOML): design, tests, measurements, [fit]"
    )
    p.add_argument("--out", help="output directory (default: results/<study name>_calibration)")
    p.add_argument(
        "--holdout",
        nargs="+",
        metavar="TEST",
        help="tests left out of the fit and predicted (default: the file's [fit] holdout)",
    )
    p.add_argument(
        "--params", help="comma-separated parameters to fit (default: the file's [fit] parameters)"
    )
    p.add_argument("--jobs", type=int, default=2, help="processes for the simulations (default 2)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def summary_record(res) -> dict:
    """The JSON summary of a calibration (calibration.json)."""
    return {
        "parameters": res.parameters.to_dict(orient="records"),
        "statements": res.statements(),
        "warnings": list(res.warnings),
        "holdout": list(res.holdout),
        "holdout_summary": res.holdout_summary,
        "chi2_nominal": res.chi2_nominal,
        "chi2_fit": res.chi2_fit,
        "n_fit_points": res.n_fit_points,
        "n_simulations": res.n_simulations,
        "simulations_by_stage": res.simulations_by_stage,
        "wall_s": res.wall_s,
        "correlation": res.correlation.to_dict(),
        "correlation_statements": res.correlation_statements(),
        "misfit": res.misfit,
        "values_SI": res.values,
        "calibrated_values_SI": res.calibrated_values,
        "undetermined": list(res.undetermined),
    }


def run(args) -> int:
    if args.jobs < 1:
        raise StudyError(f"--jobs {args.jobs}: must be at least 1")
    study = load_study(args.study)
    params = None
    if args.params is not None:
        params = [s.strip() for s in args.params.split(",") if s.strip()]
        if not params:
            raise StudyError("--params: give at least one parameter name")
    # --params first: the file's checks (enough data for the parameters) count the chosen ones
    spec = load_calibration(args.data, study, params=params)
    if args.holdout:
        bad = [h for h in args.holdout if h not in spec.data.tests]
        if bad:
            raise StudyError(
                f"--holdout {bad[0]}: not a test of {args.data}; tests: {', '.join(spec.data.tests)}"
            )
    out = Path(args.out) if args.out else Path("results") / f"{study.name}_calibration"
    with OutputLock(out, command="explorer calibrate"):
        res = calibrate(study, spec, params=params, holdout=args.holdout, jobs=args.jobs)
        name = f"{study.name}_calibrated"
        src = Path(study.source)
        if src.suffix.lower() == ".toml" and src.is_file():
            text = calibrated_study_toml(
                read_text_file(src, what="study file", limit=1 << 20),
                res.calibrated_values,
                res.unknowns,
                name=name,
                base=src.parent,
                undetermined=res.undetermined,
            )
            study_path = out / "calibrated_study.toml"
            write_text_atomic(study_path, text)
        else:
            study_path = out / "calibrated_study.json"
            write_text_atomic(study_path, dumps(res.study.resolved()))
        write_csv_atomic(out / "parameters.csv", res.parameters)
        write_csv_atomic(out / "residuals.csv", res.residuals)
        write_csv_atomic(out / "consequences.csv", res.consequences)
        write_text_atomic(out / "calibration.json", dumps(summary_record(res)))
        write_calibration_html(
            res, out / "calibration.html", title=f"Calibration of {study.name} to {args.data}"
        )
    if args.json:
        rec = summary_record(res)
        rec["calibrated_study"] = str(study_path)
        print(dumps(rec))
    else:
        for line in res.summary_lines():
            print(line)
        print(
            f"wrote {out}/: calibration.html, parameters.csv, residuals.csv, consequences.csv, "
            f"calibration.json, {study_path.name}"
        )
    sys.stdout.flush()
    return EXIT_OK
