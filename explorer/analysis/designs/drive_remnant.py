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
the balance adds it (``V_offset_null_V``), and the figure then mostly reads high, since the
full model's loop moves at null and unwinds part of the remnant.

What decides the null leakage of a compensated design is the bender state the loop leaves
at null, V_amp - n of eq (23) for each bender, and that is known only from the full model's
run: it follows the loop's own voltage path (``docs/model.md``). Where the drive test's
history is at hand, :func:`loop_null_leakage` puts that state into the same static balance,
sample by sample over the null window (:data:`NULL_WINDOW_S`, that of the full model's
``q_null_lpm``), and averages: ``q_null_loop_lpm``, with ``V_null_loop_V``, the steady bender
voltage that leaks as much, which the yield's samples then take (``yield_drive``). On the paper
study's 27 confirmed designs this is within 5 % of the full model's null leakage after the
drive test, where the drive figure reads up to 2.7 times it. A loop that hunts at null (the
spool's ``X_null_ripple_um`` above about 10 µm) moves the valve too fast for a static balance,
which then reads low (10-14 % at 15-68 µm of ripple on a 6 mm, 350 bar stage).

Pure: a study and a confirmation table in (and, for the loop's columns, a function that
returns a design's bender state at null), the table with :data:`DRIVE_COLUMNS` out.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from explorer.core.units import DISPLAY_FACTOR as F
from explorer.physics.constraints import evaluate_arrays

__all__ = [
    "DRIVE_COLUMNS",
    "NULL_STATE_COLUMNS",
    "NULL_WINDOW_S",
    "drive_swing",
    "drive_columns",
    "loop_null_leakage",
    "loop_remnant_voltage",
    "null_window_state",
]

#: the null window [s] at the end of a step test's last repeat over which the full model
#: averages its null leakage (``average_time`` of
#: :func:`explorer.physics.transient.metrics.step_metrics`)
NULL_WINDOW_S = 5e-3

#: the columns of a stored history that :func:`null_window_state` reads
NULL_STATE_COLUMNS = ("t_ms", "V_amp_l_V", "n_l_V", "V_amp_r_V", "n_r_V")

#: the columns :func:`drive_columns` adds: the step test whose drive counts and its largest
#: amplifier voltage [V], the remnant |n| of eq (24) that drive leaves [V], the controller's
#: standing offset at the bender at null [V] (dead-band compensation, else 0), and the
#: simplified null leakage per valve [L/min] and opening [µm] with both; then, from the drive
#: test's history (:func:`loop_null_leakage`), the steady bender voltage [V] that leaks as the
#: loop's own state at null does, and the leakage per valve [L/min] and mean opening [µm] of
#: the static balance along that state
DRIVE_COLUMNS = (
    "drive_test",
    "V_drive_max_V",
    "remnant_drive_V",
    "V_offset_null_V",
    "q_null_drive_lpm",
    "x_null_drive_um",
    "V_null_loop_V",
    "q_null_loop_lpm",
    "x_null_loop_um",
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


def null_window_state(history, window=NULL_WINDOW_S):
    """(V_l, V_r) [V]: V_amp - n of each bender (eq 23: the bender force is K_dv (V_amp - n))
    over the last ``window`` [s] of a stored history (the columns ``t_ms``, ``V_amp_l_V``,
    ``n_l_V``, ``V_amp_r_V``, ``n_r_V`` of ``histories/<key>.npz``): the state a step test's
    loop leaves at null. The full model's null window of the last repeat is the last
    min(:data:`NULL_WINDOW_S`, zero time) of the test: pass that as ``window``. ValueError for
    an empty history, KeyError for a missing column."""
    t = np.asarray(history["t_ms"], dtype=float) / F["ms"]
    if not t.size:
        raise ValueError("an empty history has no null window")
    w = t >= t[-1] - window
    return tuple(
        np.asarray(history[f"V_amp_{s}_V"], dtype=float)[w] - np.asarray(history[f"n_{s}_V"], dtype=float)[w]
        for s in ("l", "r")
    )


def _balance(stage, bender, A_r0, d, x0, x_max, V):
    """(x_null [m], q_null [m^3/s]) of the stage's static balance
    (:meth:`~explorer.physics.constraints.Stage.null_balance`) with the bender force K_dv V of
    eq (23), K_dv = F_b,max / V_max of the bender as the full model has it: V > 0 pushes the
    valve open, V < 0 holds it down (arrays broadcast with V)."""
    return stage.null_balance(
        A_r0, d, bender.k_rb, x0, bender.F_b_max / bender.V_max * np.asarray(V, dtype=float), x_max
    )


def loop_null_leakage(stage, bender, A_r0, d, x0, V_l, V_r, refinements=4) -> tuple[float, float, float]:
    """(q_null [m^3/s], x_null [m], V_eq [V]) per valve at the bender state a loop left at null.

    ``V_l``, ``V_r``: V_amp - n [V] of each bender over the null window (samples,
    :func:`null_window_state`); positive pushes its valve open, negative holds it down (eq 23,
    the force K_dv (V_amp - n) with the bender's own K_dv = F_b,max / V_max). The static
    balance of :func:`explorer.physics.simplified.null_float_eq11_14_18` (eqs 11, 14, 16-18) at
    each sample, averaged, quasi-statically: the loop's hold ripple makes a valve near lift-off
    lift and reseat within the window, and the balance at the mean state misses that (on the
    paper study, by up to 25 % of the leakage; averaged, within 5 %). The valve that leaks more
    counts, as in the full model's ``q_null_lpm`` (of two that leak alike, the one whose mean
    state is nearer lift-off). ``V_eq``: the steady voltage at which the balance leaks that mean,
    found between the side's extremes on a 65-point grid refined ``refinements`` times (the
    leakage is non-decreasing in V; 4 resolve 1e-7 of the range); the side's mean state where the
    valve never lifts. A_r0 [m^2], d [m], x0 [m]; ``bender`` with ``F_b_max``, ``V_max``,
    ``k_rb``, ``L_max``. NaN for empty or non-finite windows."""
    x_max = float(evaluate_arrays(stage, A_r0, d, bender.L_max, bender.F_b_max, bender.k_rb, x0)["x_max"])
    best, key = (math.nan, math.nan, math.nan), None
    for V in (V_l, V_r):
        V = np.asarray(V, dtype=float)
        if not V.size or not np.isfinite(V).all():
            continue
        x, q = _balance(stage, bender, A_r0, d, x0, x_max, V)
        q_mean, x_mean, v_mean = float(np.mean(q)), float(np.mean(x)), float(np.mean(V))
        if key is not None and (q_mean, v_mean) <= key:
            continue
        key = (q_mean, v_mean)
        if not (x > 0.0).any():
            v_eq = v_mean  # seated throughout: the mean state, seated too
        else:
            lo, hi = float(V.min()), float(V.max())
            for _ in range(refinements):
                grid = np.linspace(lo, hi, 65)
                above = _balance(stage, bender, A_r0, d, x0, x_max, grid)[1] >= q_mean
                k = min(max(int(np.searchsorted(above, True)), 1), 64)
                lo, hi = float(grid[k - 1]), float(grid[k])
            v_eq = 0.5 * (lo + hi)
        best = (q_mean, x_mean, v_eq)
    return best


def loop_remnant_voltage(stage, bender, V_eq) -> float:
    """The ranking's remnant voltage (:attr:`explorer.physics.constraints.Stage.remnant_voltage`,
    a force F_b,max |n| / V_drive that always pushes open) that carries the bender force of the
    steady ``V_eq`` [V] of :func:`loop_null_leakage` into the yield's samples: V_eq scaled from the
    bender's V_max to the stage's drive voltage. A negative V_eq (a valve that floats with no
    bender force, which the loop holds down) is taken as 0: its samples then leak at most as
    much as with no bender force."""
    return max(float(V_eq), 0.0) * stage.drive_voltage / bender.V_max


def drive_columns(study, confirmed, offsets=None, null_state=None):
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
    that: the figure then mostly reads high (``docs/model.md``).

    ``null_state``: (row, drive test label) -> (V_l, V_r) [V] of :func:`null_window_state`
    from that test's history, or None; with it, the loop's columns of :func:`loop_null_leakage`
    where the drive test is a step test (NaN where it returns None, or after a sine)."""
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
        # a step test's (its null window is the full model's q_null's; a sine may end off null)
        is_step = _STEP + label in row.keys()
        state = null_state(row, label) if null_state is not None and is_step else None
        if state is not None:
            q, x, v_eq = loop_null_leakage(
                study.stage(),
                b,
                float(row["A_r0_mm2"]) / F["mm2"],
                float(row["d_mm"]) / F["mm"],
                float(row["x0_mm"]) / F["mm"],
                *state,
            )
            cols["V_null_loop_V"][i] = v_eq
            cols["q_null_loop_lpm"][i] = q * F["lpm"]
            cols["x_null_loop_um"][i] = x * F["um"]
    at = out.columns.get_loc("q_null_lpm") + 1 if "q_null_lpm" in out.columns else len(out.columns)
    for j, c in enumerate(DRIVE_COLUMNS):
        out.insert(at + j, c, cols[c])
    return out
