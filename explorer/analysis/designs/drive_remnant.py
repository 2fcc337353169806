"""The null leakage after motion at the hysteresis remnant a design's own tests leave.

The remnant force K_dv·|n| of eqs (23)-(24) decides whether a lightly pre-compressed valve
floats off its seat at null, and how far. |n| grows with the largest voltage the amplifier
drove before the return to null. Before any transient run, the simplified model takes the
largest voltage the loop can command, min(V_max, K_a u_max) (:meth:`Study.stage`): a bound,
which overstates the leakage of a floating valve whose tests drive less. On a 5 mm spool,
280 bar stage with a CMBR05 at x0 30 µm, the tests drive 41 V, not 100 V, and the bound reads
32 % above the full model.

The full model measures each test's drive, ``V_amp_max_V`` (eq 21). Eq (24) after
``[tests] step_repeats`` drives to the largest of a design's nominal step tests (``drive_test``)
gives the remnant those tests leave, ``remnant_drive_V``. The simplified null leakage with that
remnant, ``q_null_drive_lpm``, is the figure to compare with the full model's
``q_null_lpm_at_<drive_test>``.
The comparison is tested in ``tests/physics/test_simplified_null_leakage.py``. A controller
with dead-band compensation holds a standing offset at null that pushes the valve open too;
the balance adds it (``V_offset_null_V``), and the figure is then an upper estimate, since the
full model's loop moves at null and unwinds part of the remnant.

Pure: a study and a confirmation table in, the table with :data:`DRIVE_COLUMNS` out.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from explorer.core.units import DISPLAY_FACTOR as F
from explorer.physics.constraints import evaluate_arrays

__all__ = ["DRIVE_COLUMNS", "drive_swing", "drive_columns"]

#: the columns :func:`drive_columns` adds: the step test whose drive counts and its largest
#: amplifier voltage [V], the remnant |n| of eq (24) that drive leaves [V], the controller's
#: standing offset at the bender at null [V] (dead-band compensation, else 0), and the
#: simplified null leakage per valve [L/min] and opening [µm] with both
DRIVE_COLUMNS = (
    "drive_test",
    "V_drive_max_V",
    "remnant_drive_V",
    "V_offset_null_V",
    "q_null_drive_lpm",
    "x_null_drive_um",
)

_PREFIX = "V_amp_max_V_at_"
_STEP = "repeats_at_"  # a step test's column (a sine has none)


def drive_swing(row) -> tuple[float, str]:
    """(largest amplifier voltage [V], its test's label) over a confirmed row's nominal step
    tests (``V_amp_max_V_at_<test>`` where ``repeats_at_<test>`` marks a step test; band columns
    ``..._min``/``..._max`` are not nominal). The step tests, because the static balance holds
    after a step's return to null, where the loop comes to rest; after a sine it may still hold
    the spool off null (``docs/model.md``). With no step test, every test counts. (NaN, "")
    when no test reports a drive."""
    keys = [k for k in row.keys() if isinstance(k, str)]
    steps = {k[len(_STEP) :] for k in keys if k.startswith(_STEP)}
    found = {}
    for k in keys:
        if k.startswith(_PREFIX) and not k.endswith(("_min", "_max")):
            label = k[len(_PREFIX) :]
            try:
                v = float(row[k])
            except (TypeError, ValueError):
                continue
            if math.isfinite(v):
                found[label] = v
    use = {lab: v for lab, v in found.items() if lab in steps} or found
    if not use:
        return math.nan, ""
    label = max(use, key=lambda lab: (use[lab], lab))
    return use[label], label


def drive_columns(study, confirmed, offsets=None):
    """``confirmed`` (one row per confirmed design: ``bender``, ``A_r0_mm2``, ``d_mm``,
    ``x0_mm`` and the full model's ``V_amp_max_V_at_<test>``) with :data:`DRIVE_COLUMNS` added
    after ``q_null_lpm``: the drive of :func:`drive_swing`, so that ``q_null_drive_lpm`` compares
    with the full model's ``q_null_lpm_at_<drive_test>``. A row with no measured drive (every
    run failed) or a bender not in the study's catalog gets NaN and an empty ``drive_test``.

    ``offsets``: rank -> the standing offset [V at the bender] the design's controller holds at
    null (dead-band compensation, K_a times
    :meth:`explorer.physics.transient.system.TransientSystem.compensation_offset`; absent: 0).
    The offset pushes the valve open as the remnant does (eq 23: K_dv (V_amp - n)), so the balance
    takes |n| + offset. With compensation the full model's loop moves at null and leaks less than
    that: the figure is then an upper estimate (``docs/model.md``)."""
    if confirmed is None or not len(confirmed):
        return confirmed
    out = confirmed.copy()
    cols = {c: np.full(len(out), np.nan) for c in DRIVE_COLUMNS if c != "drive_test"}
    cols["drive_test"] = np.full(len(out), "", dtype=object)
    for i, (_, row) in enumerate(out.iterrows()):
        swing, label = drive_swing(row)
        if not math.isfinite(swing) or row.get("bender") not in study.catalog.names:
            continue
        cols["drive_test"][i] = label
        stage = study.stage(V_swing=swing)
        rem = abs(float(stage.remnant_voltage))
        off = float((offsets or {}).get(row.get("rank"), 0.0))
        stage = dataclasses.replace(stage, remnant_voltage=rem + off)
        b = study.catalog[row["bender"]]
        o = evaluate_arrays(
            stage,
            float(row["A_r0_mm2"]) / F["mm2"],
            float(row["d_mm"]) / F["mm"],
            b.L_max,
            b.F_b_max,
            b.k_rb,
            float(row["x0_mm"]) / F["mm"],
        )
        cols["V_drive_max_V"][i] = swing
        cols["remnant_drive_V"][i] = rem
        cols["V_offset_null_V"][i] = off
        cols["q_null_drive_lpm"][i] = float(o["q_null"]) * F["lpm"]
        cols["x_null_drive_um"][i] = float(o["x_null"]) * F["um"]
    at = out.columns.get_loc("q_null_lpm") + 1 if "q_null_lpm" in out.columns else len(out.columns)
    for j, c in enumerate(DRIVE_COLUMNS):
        out.insert(at + j, c, cols[c])
    return out
