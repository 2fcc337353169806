"""Ring-bender catalogs: the bundled Noliac CMBR table and user files of the same columns.

A catalog is a CSV file with the unit in every column name (see ``catalog/README.md``).
The bundled one is packaged as ``explorer._catalog`` so it loads from an installed wheel
as well as from a source checkout.
"""

from __future__ import annotations

import csv
import difflib
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from explorer.core.errors import CatalogError
from explorer.core.io import read_text_file
from explorer.core.sources import PACKAGE_ROOT
from explorer.physics.params import Bender

__all__ = ["Catalog", "load_catalog", "default_catalog_path", "DEFAULT_CATALOG", "MAX_CATALOG_BYTES"]

DEFAULT_CATALOG = "noliac_cmbr.csv"

# column -> (Bender field, factor to SI, required)
_COLUMNS = {
    "L_max_um": ("L_max", 1e-6, True),
    "F_b_max_N": ("F_b_max", 1.0, True),
    "k_rb_N_per_um": ("k_rb", 1e6, True),
    "V_max_V": ("V_max", 1.0, False),
    "outer_diameter_mm": ("outer_diameter", 1e-3, False),
    "inner_diameter_mm": ("inner_diameter", 1e-3, False),
    "height_mm": ("height", 1e-3, False),
}
_POSITIVE = {"L_max_um", "F_b_max_N", "k_rb_N_per_um", "V_max_V"}


def default_catalog_path():
    """The bundled catalog, from the installed package or the source tree."""
    try:
        res = resources.files("explorer._catalog") / DEFAULT_CATALOG
        if res.is_file():
            return res
    except ModuleNotFoundError:
        pass
    return PACKAGE_ROOT.parent / "catalog" / DEFAULT_CATALOG


@dataclass(frozen=True)
class Catalog:
    """An ordered set of benders, looked up by name."""

    benders: tuple[Bender, ...]
    source: str = ""

    @property
    def names(self) -> list[str]:
        return [b.name for b in self.benders]

    def __len__(self) -> int:
        return len(self.benders)

    def __iter__(self):
        return iter(self.benders)

    def __getitem__(self, name: str) -> Bender:
        for b in self.benders:
            if b.name == name:
                return b
        raise CatalogError(
            f"unknown bender {name!r} in {self.source or 'the catalog'}; known: {', '.join(self.names)}"
        ) from None

    def select(self, names) -> Catalog:
        """The benders named (``"all"`` for every one), in the order given."""
        if names == "all":
            return self
        return Catalog(tuple(self[n] for n in names), self.source)

    def to_frame(self):
        import pandas as pd  # deferred: a hand-off to the user; loading a catalog needs no pandas

        return pd.DataFrame(
            {
                "bender": self.names,
                "L_max_um": [b.L_max * 1e6 for b in self.benders],
                "F_b_max_N": [b.F_b_max for b in self.benders],
                "k_rb_N_per_um": [b.k_rb * 1e-6 for b in self.benders],
                "V_max_V": [b.V_max for b in self.benders],
                "K_dv_N_per_V": [b.K_dv for b in self.benders],
                "outer_diameter_mm": [b.outer_diameter * 1e3 for b in self.benders],
                "inner_diameter_mm": [b.inner_diameter * 1e3 for b in self.benders],
                "height_mm": [b.height * 1e3 for b in self.benders],
            }
        )


#: a catalog is a table of benders (the bundled one is 1.5 kB); anything larger is not one
MAX_CATALOG_BYTES = 1 << 20
#: columns a catalog may carry that are text, not numbers (catalog/README.md)
_TEXT_COLUMNS = ("source",)


def _printable(text: str, limit: int = 40) -> str:
    """A short, printable prefix of ``text`` for a message: never echo a file's contents."""
    head = "".join(ch if ch.isprintable() else "?" for ch in text[:limit])
    return repr(head) + ("..." if len(text) > limit else "")


def _cell_number(name: str, i: int, col: str, raw: str) -> float:
    try:
        value = float(raw)
    except ValueError:
        raise CatalogError(
            f"catalog file {name}, row {i}, column {col!r}: {_printable(raw, 20)} is not a number"
        ) from None
    if not math.isfinite(value):
        raise CatalogError(
            f"catalog file {name}, row {i}, column {col!r}: {_printable(raw, 20)}; must be finite"
        )
    if (col in _POSITIVE and value <= 0) or value < 0:
        raise CatalogError(
            f"catalog file {name}, row {i}, column {col!r}: {_printable(raw, 20)}; "
            f"must be {'> 0' if col in _POSITIVE else '>= 0'}"
        )
    return value


def load_catalog(path=None) -> Catalog:
    """Read a bender catalog (CSV); ``None`` reads the bundled Noliac CMBR table.

    The file must be a regular file of at most :data:`MAX_CATALOG_BYTES`, UTF-8 (with or
    without a BOM); messages quote at most a short printable prefix of what the file holds.

    Raises
    ------
    CatalogError
        Missing, unreadable or non-regular file, missing, unknown or repeated column,
        non-numeric, non-finite or non-positive cell, duplicate model; the message names the
        file, the row (1 = header) and the column.
    """
    src = default_catalog_path() if path is None else Path(path)
    name = str(path) if path is not None else f"bundled catalog {DEFAULT_CATALOG}"
    text = read_text_file(src, name=name, limit=MAX_CATALOG_BYTES, what="catalog file", error=CatalogError)
    try:
        rows = list(csv.reader(text.splitlines()))
    except csv.Error as exc:
        raise CatalogError(f"catalog file {name} is not a CSV table ({exc})") from None
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows:
        raise CatalogError(f"catalog file {name} is empty")
    header = [h.strip() for h in rows[0]]
    known = ["model", *_COLUMNS, *_TEXT_COLUMNS]
    if "model" not in header:
        raise CatalogError(
            f"catalog file {name}: missing column 'model' (the header starts "
            f"{_printable(','.join(header), 24)}); required: model, "
            + ", ".join(c for c, v in _COLUMNS.items() if v[2])
        )
    for j, col in enumerate(header):
        if col not in known:
            near = difflib.get_close_matches(col, known, n=1, cutoff=0.5) or difflib.get_close_matches(
                col.lower(), [k.lower() for k in known], n=1, cutoff=0.5
            )
            hint = ""
            if near:
                hint = f"; did you mean {next(k for k in known if k.lower() == near[0].lower())!r}?"
            raise CatalogError(
                f"catalog file {name}, row 1: unknown column {_printable(col)}{hint} "
                f"(known: {', '.join(known)})"
            )
        if col in header[:j]:
            raise CatalogError(f"catalog file {name}, row 1: column {col!r} appears twice")
    for col, (_, _, required) in _COLUMNS.items():
        if required and col not in header:
            raise CatalogError(
                f"catalog file {name}: missing column {col!r}; required: model, "
                + ", ".join(c for c, v in _COLUMNS.items() if v[2])
            )
    benders, seen = [], {}
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise CatalogError(f"catalog file {name}, row {i}: {len(row)} cells, header has {len(header)}")
        cells = dict(zip(header, (c.strip() for c in row)))
        model = cells["model"]
        if not model:
            raise CatalogError(f"catalog file {name}, row {i}, column 'model': empty name")
        if not model.isprintable() or len(model) > 64:
            raise CatalogError(
                f"catalog file {name}, row {i}, column 'model': {_printable(model)} is not "
                "a name (printable, at most 64 characters)"
            )
        if model in seen:
            raise CatalogError(
                f"catalog file {name}, row {i}, column 'model': duplicate model "
                f"{model!r} (first at row {seen[model]})"
            )
        seen[model] = i
        kw = {}
        for col, (field_name, factor, _) in _COLUMNS.items():
            if col not in cells or cells[col] == "":
                if col in header and _COLUMNS[col][2]:
                    raise CatalogError(f"catalog file {name}, row {i}, column {col!r}: empty cell")
                continue
            kw[field_name] = _cell_number(name, i, col, cells[col]) * factor
        benders.append(Bender(name=model, **kw))
    if not benders:
        raise CatalogError(f"catalog file {name} has no bender rows")
    return Catalog(tuple(benders), name)
