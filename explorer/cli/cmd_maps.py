"""``explorer maps STUDY [--png]``: the paper's maps and the feasibility map (self-contained HTML)."""

from __future__ import annotations

from pathlib import Path

from explorer.analysis.survey.study_survey import run_study
from explorer.core.errors import EXIT_OK
from explorer.core.outdir import prepare_output_dir
from explorer.inputs.study import load_study
from explorer.plots.report_page import map_figures, write_maps, write_pngs


def add_arguments(mp) -> None:
    mp.add_argument("study")
    mp.add_argument("--out", help="output directory (default results/<study name>)")
    mp.add_argument(
        "--png",
        action="store_true",
        help="also a static PNG of every figure (the paper's maps, the feasibility map "
        "and the Pareto plot; needs kaleido and Chromium)",
    )


def run(args) -> int:
    study = load_study(args.study)
    out = Path(args.out) if args.out else Path("results") / study.name
    # a file given as --out (or under one): the one-line user error, before any work
    prepare_output_dir(out, "--out")
    result = run_study(study)
    for path in write_maps(study, out, result):
        print(f"maps: {path}")
    if args.png:
        for path in write_pngs(map_figures(study, result), out / "png"):
            print(f"png: {path}")
    return EXIT_OK
