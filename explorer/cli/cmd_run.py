"""``explorer run STUDY``: sweep, rank and confirm a study; write every output."""

from __future__ import annotations

import sys
from pathlib import Path

from explorer.analysis.survey.diagnosis import no_feasible_diagnosis
from explorer.cli.common import CONFIRMED_COLUMNS, SUMMARY_COLUMNS, print_table, say
from explorer.core.errors import (
    EXIT_NO_DESIGN_MEETS,
    EXIT_NO_FEASIBLE_DESIGN,
    EXIT_OK,
    EXIT_SIMULATIONS_FAILED,
    EXIT_YIELD_NOT_MET,
    StudyError,
)
from explorer.inputs.study import load_study
from explorer.inputs.study.requirements import requirements_lines


def add_arguments(r) -> None:
    r.add_argument("study", help="study file (TOML)")
    r.add_argument("--out", help="output directory (default results/<study name>)")
    r.add_argument("--jobs", type=int, help="parallel simulations (default: the study's, else 2)")
    r.add_argument(
        "--backend", choices=("loky", "serial", "dask"), help="where simulations run (default loky)"
    )
    r.add_argument(
        "--scheduler",
        help="dask scheduler address, e.g. tcp://HOST:8786, or 'from-study' to use the "
        "study file's [execution].scheduler (a study's address is never used "
        "unconfirmed: dask runs pickled code); implies --backend dask; without it "
        "--backend dask starts a LocalCluster of --jobs workers",
    )
    r.add_argument("--no-confirm", action="store_true", help="sweep and rank only, no full-model runs")
    r.add_argument(
        "--quiet", action="store_true", help="no stage lines and no progress bars (the results still print)"
    )


def confirmed_what(sources, rounds: int | None = None) -> str:
    """What the confirmed designs are, from their ``source`` column: "the top 5 designs, the
    optimiser's optimum and 1 reference design of the study" (a reference design is not one of
    the top designs); with the search's ``rounds``: "the 11 designs of 4 search rounds, ..."."""
    sources = list(sources)
    n_opt, n_ref = sources.count("optimiser"), sources.count("reference")
    n_top = len(sources) - n_opt - n_ref
    s = "s" if n_top != 1 else ""
    if rounds is not None:
        parts = (
            [f"the {n_top} design{s} of {rounds} search round{'s' if rounds != 1 else ''}"] if n_top else []
        )
    else:
        parts = [f"the top {n_top} design{s}"] if n_top else []
    if n_opt:
        parts.append("the optimiser's optimum")
    if n_ref:
        parts.append(f"{n_ref} reference design{'s' if n_ref != 1 else ''} of the study")
    return (
        ", ".join(parts[:-1]) + " and " + parts[-1]
        if len(parts) > 1
        else (parts[0] if parts else "no design")
    )


def _announce(line: str) -> None:
    print(line, flush=True)


def run(args) -> int:
    study = load_study(args.study)
    if args.scheduler and args.backend not in (None, "dask"):
        raise StudyError(f"--scheduler {args.scheduler} needs --backend dask (got --backend {args.backend})")
    backend = "dask" if args.scheduler and args.backend is None else args.backend
    if args.jobs is not None and args.jobs < 1:
        raise StudyError(f"--jobs {args.jobs}: at least 1")
    out = Path(args.out) if args.out else Path("results") / study.name
    # the first line at once, each stage's as it starts, flushed (also through a pipe)
    say(f"study {study.name!r} ({study.source}), hash {study.content_hash()[:12]} -> {out}")
    sys.stdout.flush()
    # deferred: the first line before the full model's, the optimiser's and the report's imports
    from explorer.analysis.search import exit_status
    from explorer.pipeline import run_pipeline

    res = run_pipeline(
        study,
        out,
        backend=backend,
        jobs=args.jobs,
        scheduler=args.scheduler,
        confirm_top=0 if args.no_confirm else None,
        progress=False if args.quiet else None,
        announce=None if args.quiet else _announce,
    )
    s = res.study_result.summary()
    say(
        f"{s['points']} design points, {s['feasible']} feasible; violations: "
        + ", ".join(f"{k} {v}" for k, v in s["violations"].items())
    )
    if not s["feasible"]:
        say(no_feasible_diagnosis(res.study_result, res.optimum))
    elif res.confirmed is None:
        say(
            f"top {min(study.ranking.top_k, s['feasible'])} designs "
            f"(Pareto front of {s['pareto_front']} on qvr_max and stroke margin):"
        )
        print_table(res.study_result.top, SUMMARY_COLUMNS)
    else:
        n_tests = len(res.tasks) // max(len(res.confirmed), 1)
        what = confirmed_what(
            res.confirmed["source"], res.search.n_rounds if res.search is not None else None
        )
        say(
            f"confirmed {what} with {n_tests} full-model tests each "
            f"({res.computed} simulations run, {len(res.tasks) - res.computed} from the cache):"
        )
        say("\n".join(requirements_lines(res.requirements)))
        print_table(res.confirmed, CONFIRMED_COLUMNS)
        if res.answer is not None:  # the answer in one sentence, first after the tables
            say(res.answer["sentence"])
    if res.optimum is not None:
        o = res.optimum
        say(
            "optimiser: "
            + (o.optimum.get("why_not_better", "") if o.feasible else o.optimum.get("message", ""))
        )
    rec = res.recommendation  # one design to build, and why
    if rec and rec.get("design"):
        status = rec.get("status")  # "meets" / "no design meets", when the recommendation has it
        say("recommendation" + (f" ({status})" if status else "") + ": " + " ".join(rec["sentences"][:2]))
        if rec.get("warning"):
            say("warning: " + rec["warning"])
    for name, path in res.files.items():
        say(f"{name}: {path}")
    say("timings: " + ", ".join(f"{k[:-2]} {v:.2f} s" for k, v in res.timings.items()))
    if not s["feasible"]:
        print(f"the study is valid but has no feasible design (exit status {EXIT_NO_FEASIBLE_DESIGN})")
        return EXIT_NO_FEASIBLE_DESIGN
    if res.n_failures:
        print(f"completed with {res.n_failures} failures (see the 'failures' column of confirmed.csv)")
        return EXIT_SIMULATIONS_FAILED
    if res.answer is not None and exit_status(res.answer) != EXIT_OK:
        status = exit_status(res.answer)
        what = (
            "no design meets the requirements"
            if status == EXIT_NO_DESIGN_MEETS
            else "no design meets min_yield"
        )
        print(
            f"completed: {what} (exit status {status}; the nearest miss and the trade-offs: recommendation.json)"
        )
        return status
    print("completed with 0 failures")
    if rec and rec.get("design") and rec.get("yield_required") and not rec.get("meets_min_yield"):
        return EXIT_YIELD_NOT_MET
    return EXIT_OK
