"""``explorer schema``: the JSON Schema of a study file, from the sections' own definitions (the
copy shipped in the package, ``explorer/inputs/study/study.schema.json``, is the same text)."""

from __future__ import annotations

import json

from explorer.core.errors import EXIT_OK
from explorer.inputs.study import study_schema


def add_arguments(p) -> None:
    p.add_argument("--indent", type=int, default=2, help="JSON indentation (default 2)")


def run(args) -> int:
    print(json.dumps(study_schema(), indent=args.indent, ensure_ascii=False))
    return EXIT_OK
