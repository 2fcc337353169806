"""``explorer catalog [--catalog FILE]``: the ring benders of a catalog."""

from __future__ import annotations

from explorer.cli.common import print_table
from explorer.core.errors import EXIT_OK
from explorer.inputs.catalog import load_catalog


def add_arguments(c) -> None:
    c.add_argument("--catalog", help="catalog CSV (default: the bundled Noliac CMBR table)")


def run(args) -> int:
    cat = load_catalog(args.catalog)
    print(f"{cat.source}:")
    print_table(cat.to_frame(), list(cat.to_frame().columns))
    return EXIT_OK
