"""``explorer evaluate STUDY --Ar0 … --d … --bender …``: one design through the simplified model
and the constraints (numpy only: starts fast)."""

from __future__ import annotations

from explorer.analysis.designs.point import evaluate
from explorer.cli.common import design_arguments
from explorer.cli.plausible import check_plausible
from explorer.core.errors import EXIT_OK
from explorer.core.io import dumps
from explorer.inputs.study import load_study


def add_arguments(e) -> None:
    design_arguments(e)
    e.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    study = load_study(args.study)
    check_plausible(args, ("--Ar0", "--d", "--x0"))  # values given with a unit too
    rec = evaluate(study, A_r0=args.Ar0, d=args.d, bender=args.bender, x0=args.x0)  # SI
    if args.json:
        print(dumps(rec))
    else:
        width = max(len(k) for k in rec)
        for k, v in rec.items():
            print(f"{k:<{width}}  {v:.6g}" if isinstance(v, float) else f"{k:<{width}}  {v}")
    return EXIT_OK
