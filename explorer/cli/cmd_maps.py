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


def run_recommendation(out: Path, study) -> dict | None:
    """The recommended design of a run of this same study (``study.json`` with its content hash)
    written into ``out``, or None."""
    import json

    try:
        made = json.loads((out / "study.json").read_text(encoding="utf-8"))
        rec = json.loads((out / "recommendation.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(made, dict) or made.get("hash") != study.content_hash() or not isinstance(rec, dict):
        return None
    design = rec.get("design")
    return design if isinstance(design, dict) and {"A_r0_mm2", "d_mm", "bender"} <= design.keys() else None


def run(args) -> int:
    study = load_study(args.study)
    out = Path(args.out) if args.out else Path("results") / study.name
    # a file given as --out (or under one): the one-line user error, before any work
    prepare_output_dir(out, "--out")
    result = run_study(study)
    rec = run_recommendation(out, study)  # a run's recommendation in this folder: the report's star
    for path in write_maps(study, out, result, recommended=rec):
        print(f"maps: {path}")
    if args.png:
        for path in write_pngs(map_figures(study, result, recommended=rec), out / "png"):
            print(f"png: {path}")
    return EXIT_OK
