"""Many designs at once through the simplified model: :func:`evaluate_designs` takes arrays, lists,
a pandas table or named design strings and returns one row per design (the columns of
``ranked.csv``, display units), vectorised through :func:`explorer.analysis.designs.point.design_columns`.

Designs are given

* as keyword arrays (broadcast together): ``A_r0=[1e-7, 1.2e-7]`` [m^2] or ``["0.1 mm^2", ...]``,
  ``d="1 mm"``, ``bender=["CMBR08", "CMBR07"]``, ``x0`` (None: the study's x0 rule per design);
* as a pandas table: columns ``A_r0``, ``d``, ``bender`` (``x0``, ``name``), SI numbers or unit
  strings, or the ranked table's own ``A_r0_mm2``, ``d_mm``, ``x0_mm`` (display units), so a
  slice of ``result.ranked`` evaluates back to itself;
* as named design strings (``explorer compare --design``): ``"paper: A_r0=0.1 mm^2, d=1 mm,
  bender=CMBR08"`` (``x0=...`` optional; a bare number takes the unit of the ranked table's
  column: mm² for A_r0, mm for d and x0);
* as :class:`explorer.inputs.study.reference_designs.ReferenceDesign` s or :class:`explorer.analysis.designs.point.Design` s.

x0 of a design may be a length, ``"fail-safe"`` (eq 34), ``"minimum"`` (eq 32) or None (the
study's x0 rule).
"""

from __future__ import annotations

import re
from collections.abc import Mapping

import numpy as np
import pandas as pd

from explorer.analysis.designs.point import _si, design_columns, study_x0
from explorer.core.errors import StudyError
from explorer.core.units import DISPLAY_FACTOR
from explorer.inputs.study import Study
from explorer.physics.constraints import X0_RULES
from explorer.physics.params import Bender

__all__ = ["evaluate_designs", "parse_design_spec", "designs_frame", "DESIGN_KEYS"]

#: design keys, their SI unit and the display column of the ranked table (and its unit)
DESIGN_KEYS = {"A_r0": ("m^2", "A_r0_mm2", "mm^2"), "d": ("m", "d_mm", "mm"), "x0": ("m", "x0_mm", "mm")}

_SPEC = re.compile(r"^\s*(?:(?P<name>[^:=,]+?)\s*:)?\s*(?P<body>.*)$")


def parse_design_spec(text: str, where: str = "--design") -> dict:
    """``"name: A_r0=0.1 mm^2, d=1 mm, bender=CMBR08[, x0=0.05 mm]"`` -> a dict with ``name``,
    ``A_r0``, ``d``, ``bender`` (and ``x0``) as written (quantity strings); a bare number takes
    the ranked table's unit (mm² for A_r0, mm for d and x0). Raises StudyError naming what is
    wrong."""
    m = _SPEC.match(str(text))
    name = (m.group("name") or "").strip()
    out: dict = {}
    for part in filter(None, (p.strip() for p in m.group("body").split(","))):
        if "=" not in part:
            raise StudyError(f"{where} {text!r}: {part!r} is not key=value (keys: A_r0, d, bender, x0)")
        key, value = (s.strip() for s in part.split("=", 1))
        canon = {"ar0": "A_r0", "a_r0": "A_r0", "d": "d", "bender": "bender", "x0": "x0"}.get(key.lower())
        if canon is None:
            raise StudyError(f"{where} {text!r}: unknown key {key!r}; the keys are A_r0, d, bender, x0")
        if canon != "bender":
            try:
                float(value)
                value = f"{value} {DESIGN_KEYS[canon][2]}"  # a bare number: the display unit
            except ValueError:
                pass
        out[canon] = value
    missing = [k for k in ("A_r0", "d", "bender") if k not in out]
    if missing:
        raise StudyError(
            f"{where} {text!r}: missing {', '.join(missing)} (write e.g. "
            '"paper: A_r0=0.1 mm^2, d=1 mm, bender=CMBR08")'
        )
    out["name"] = name or f"{out['bender']} A_r0={out['A_r0']} d={out['d']}"
    return out


def _column_si(values, key: str, n: int, *, display: bool = False) -> np.ndarray:
    """One design quantity for ``n`` designs [SI]: numbers (SI, or the display unit when
    ``display``) or unit strings, each checked like a single design's."""
    unit, _, disp_unit = DESIGN_KEYS[key]
    arr = np.asarray(values, dtype=object)
    arr = np.broadcast_to(arr, (n,)) if arr.ndim == 0 else arr.reshape(-1)
    if arr.size != n:
        raise StudyError(f"{key}: {arr.size} values for {n} designs")
    factor = DISPLAY_FACTOR[disp_unit.replace("^", "")] if display else 1.0
    return np.array(
        [_si(v if isinstance(v, str) else float(v) / factor, unit, key, positive=key != "x0") for v in arr],
        dtype=float,
    )


def designs_frame(designs) -> pd.DataFrame:
    """A table of designs from a DataFrame, a sequence of dicts or of design strings."""
    if isinstance(designs, pd.DataFrame):
        return designs.reset_index(drop=True)
    if isinstance(designs, str):
        designs = [designs]
    rows = []
    for i, item in enumerate(designs):
        if isinstance(item, str):
            rows.append(parse_design_spec(item))
        elif isinstance(item, Mapping):
            rows.append(dict(item))
        elif hasattr(item, "A_r0") and hasattr(item, "bender"):  # a Design or a reference design
            rows.append(
                {k: getattr(item, k) for k in ("name", "A_r0", "d", "bender", "x0") if hasattr(item, k)}
            )
        else:
            raise StudyError(
                f"design {i + 1}: {item!r} is not a design (a dict, a Design or "
                '"name: A_r0=..., d=..., bender=...")'
            )
    return pd.DataFrame(rows)


def evaluate_designs(study: Study, designs=None, *, A_r0=None, d=None, bender=None, x0=None) -> pd.DataFrame:
    """Every output and margin of many designs, one row each (display units, ``ranked.csv``
    columns; a ``name`` column first when the designs are named).

    Parameters
    ----------
    study : Study
    designs : pandas.DataFrame, sequence of dicts / design strings / Designs, optional
        (see the module docstring); else the keyword arrays
    A_r0, d : float or array [m^2], [m], or unit strings (one for all, or one per design)
    bender : str / Bender, or a sequence of them
    x0 : float [m], str, array, or None for the study's x0 rule (per design)
    """
    if designs is not None:
        frame = designs_frame(designs)
        cols = {c: frame[c].to_numpy(dtype=object) for c in frame.columns}
        names = cols.get("name")
        n = len(frame)

        def pick(key):
            if key in cols:
                return cols[key], False
            disp = DESIGN_KEYS[key][1]
            if disp in cols:
                return cols[disp], True
            return None, False

        A, A_disp = pick("A_r0")
        D, D_disp = pick("d")
        X, X_disp = pick("x0")
        B = cols.get("bender")
        missing = [k for k, v in (("A_r0", A), ("d", D), ("bender", B)) if v is None]
        if missing:
            raise StudyError(
                f"designs: no column {', '.join(missing)} (columns A_r0, d, bender[, x0], in SI "
                "or with units, or the ranked table's A_r0_mm2, d_mm, x0_mm)"
            )
    else:
        if A_r0 is None or d is None or bender is None:
            raise StudyError("evaluate_designs needs designs= or A_r0=, d= and bender=")
        parts = [np.asarray(v, dtype=object) for v in (A_r0, d, bender)] + (
            [np.asarray(x0, dtype=object)] if x0 is not None else []
        )
        shape = np.broadcast_shapes(*(p.shape for p in parts))
        n = int(np.prod(shape)) if shape else 1
        A, D, B = (np.broadcast_to(p, shape).reshape(-1) for p in parts[:3])
        X = np.broadcast_to(parts[3], shape).reshape(-1) if x0 is not None else None
        A_disp = D_disp = X_disp = False
        names = None
    if n == 0:
        return pd.DataFrame(
            columns=list(design_columns(study.stage(), [], [], [], [], fail_safe=study.fail_safe))
        )
    A_si = _column_si(A, "A_r0", n, display=A_disp)
    D_si = _column_si(D, "d", n, display=D_disp)
    benders = [
        b if isinstance(b, Bender) else study.catalog[str(b)]
        for b in np.broadcast_to(np.asarray(B, dtype=object), (n,))
    ]
    x0_si = _x0_si(study, X, X_disp, D_si, benders, n, A_si)
    table = pd.DataFrame(design_columns(study.stage(), A_si, D_si, benders, x0_si, fail_safe=study.fail_safe))
    if names is not None:
        table.insert(0, "name", [str(v) for v in names])
    return table


def _x0_si(study: Study, X, display: bool, D_si: np.ndarray, benders, n: int, A_si=None) -> np.ndarray:
    """x0 per design [m]: the values given; an entry None / NaN (or no x0 at all) takes the
    study's x0 rule (:func:`explorer.analysis.designs.point.study_x0`), an entry naming a rule
    ("fail-safe" eq 34, "minimum" eq 32, "free") that rule, at the design's A_r0, d and bender."""
    A_si = np.ones(n) if A_si is None else A_si
    ruled = study_x0(study, A_si, D_si, benders)
    by_rule = {}
    out = ruled.copy()
    if X is None:
        return out
    X = np.broadcast_to(np.asarray(X, dtype=object), (n,))
    for i, v in enumerate(X):
        if v is None or (not isinstance(v, str) and not np.isfinite(float(v))):
            continue
        if isinstance(v, str) and v.strip() in X0_RULES:
            rule = v.strip()
            if rule not in by_rule:
                by_rule[rule] = study_x0(study, A_si, D_si, benders, rule)
            out[i] = by_rule[rule][i]
        else:
            out[i] = _column_si([v], "x0", 1, display=display)[0]
    return out
