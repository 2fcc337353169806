"""Writing a study file back with some values changed, the user's comments and layout kept.

The one place that edits a study's TOML text (the rest of the package reads studies through
:func:`explorer.inputs.study.load_study`). Used by the calibration to write the calibrated study:
the user's own file with the fitted values in their sections.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import tomlkit

__all__ = ["study_toml_with"]


def study_toml_with(
    original_text: str,
    values: Mapping[tuple[str, str], object],
    *,
    name: str | None = None,
    base: Path | None = None,
    header: str | None = None,
    tag: str | None = None,
) -> str:
    """``original_text`` (a study's TOML) with ``values[(section, key)]`` written (a string with
    a unit, or a number for a dimensionless key), each with the comment ``tag``; ``[study] name``
    set to ``name`` when given; a relative ``[design_space] catalog`` made absolute from ``base``
    (the original's directory) so the new file reads from anywhere; ``header`` as a comment on
    the first line. Comments and layout of the original are kept (tomlkit)."""
    if header:
        # As text before parsing: inserting into ``doc.body`` bypasses tomlkit's key index,
        # and a later ``doc["study"]["name"] = ...`` then hits the comment instead of the table.
        lines = "".join(f"# {line}\n".replace("# \n", "#\n") for line in header.splitlines())
        original_text = lines + original_text
    doc = tomlkit.parse(original_text)
    ds = doc.get("design_space")
    if base is not None and ds is not None and isinstance(ds.get("catalog"), str):
        cat = Path(str(ds["catalog"]))
        if not cat.is_absolute():
            ds["catalog"] = str((Path(base) / cat).resolve())
    for (section, key), value in values.items():
        if section not in doc:
            doc[section] = tomlkit.table()
        doc[section][key] = value
        if tag:
            doc[section][key].comment(tag)
    if name is not None:
        if "study" not in doc:
            doc["study"] = tomlkit.table()
        doc["study"]["name"] = name
    return tomlkit.dumps(doc)
