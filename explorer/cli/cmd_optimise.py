"""``explorer optimise STUDY [--out DIR] [--json] [--objective NAME]``: the exact best design under
the study's requirements and the Pareto front."""

from __future__ import annotations

from pathlib import Path

from explorer.analysis.optimise import OBJECTIVES, optimise
from explorer.core.errors import EXIT_NO_FEASIBLE_DESIGN, EXIT_OK
from explorer.core.io import dumps, write_csv_atomic, write_text_atomic
from explorer.core.outdir import OutputLock
from explorer.inputs.study import load_study


def add_arguments(p) -> None:
    p.add_argument("study", help="study file (TOML)")
    p.add_argument("--out", help="output directory (default results/<study name>)")
    p.add_argument("--json", action="store_true", help='print {"optimum": ..., "pareto": [...]}')
    p.add_argument("--objective", choices=list(OBJECTIVES), help="override the study's [optimise].objective")


def run(args) -> int:
    """``explorer optimise STUDY [--out DIR] [--json] [--objective NAME]``."""
    study = load_study(args.study)
    out = Path(args.out) if args.out else Path("results") / study.name
    with OutputLock(out, command=f"explorer optimise {study.source}"):  # one writer per directory
        return _run(args, study, out)


def _run(args, study, out: Path) -> int:
    res = optimise(study, objective=getattr(args, "objective", None))
    payload = res.to_json_dict()
    text_opt = dumps(payload["optimum"])
    write_csv_atomic(out / "pareto.csv", res.pareto)
    write_text_atomic(out / "optimum.json", text_opt + "\n")
    if args.json:
        print(dumps(payload))
        return EXIT_OK if res.feasible else EXIT_NO_FEASIBLE_DESIGN
    o = res.optimum
    print(f"study {study.name!r} ({study.source}): objective {res.objective}")
    if res.feasible:
        print(o["why_not_better"])
    else:
        print(o["message"])
    for w in res.warnings:
        print(f"warning: {w}")
    n_front = int(res.pareto["on_front"].sum())
    print(
        f"outputs: {out / 'pareto.csv'} ({len(res.pareto)} rows, {n_front} on the front), {out / 'optimum.json'}"
    )
    if not res.feasible:
        print(
            f"the study is valid but no design meets its constraints and requirements "
            f"(exit status {EXIT_NO_FEASIBLE_DESIGN})"
        )
        return EXIT_NO_FEASIBLE_DESIGN
    return EXIT_OK
