"""A virtual test bench (``explorer.analysis.bench.testbench``): the datasheet of one design from the full model, in the manner of
ISO 10770-1 (frequency response at several amplitudes, step responses, flow curve, internal
leakage, supply-pressure sensitivity) and its equivalent second-order transfer function.

Every frequency point, step, hold and curve is one independent simulation (a *job*: label,
system, test). :func:`datasheet_jobs` lists the first round, :func:`refinement_jobs` the second
(points inside the -3 dB and -90 deg brackets); a *runner* runs a list of jobs and returns one
record per label, so the same datasheet comes from an in-process loop
(:func:`serial_runner`) or from the pipeline's executors and cache. :func:`build_datasheet`
does both rounds and :func:`assemble` turns the records into tables (pandas) and the JSON
summary of the contract.

The API functions :func:`frequency_response` and :func:`datasheet` (``explorer.frequency_response``,
``explorer.datasheet``) take a study and a design and run in this process by default; pass the
pipeline's runner (:func:`explorer.pipeline.datasheets.pipeline_runner`) for its executors and
cache.

SI inside; the tables carry display units in their column names.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd

from explorer.analysis.designs.full_model import design_system
from explorer.core.units import DISPLAY_FACTOR as F
from explorer.core.units import parse_quantity
from explorer.inputs.study.datasheet import REFERENCE_MOOG_SERIES_30, DatasheetSpec
from explorer.physics.transient import simulate
from explorer.physics.transient.benches import StepTest
from explorer.physics.transient.flowcurve import flow_curve, hold_test, load_flow, triangle_test
from explorer.physics.transient.freqresp import (
    crossing,
    default_bias,
    log_frequencies,
    refinement_frequencies,
    sine_point,
    trim_at_lag,
    unwrap_lag,
)
from explorer.physics.transient.leakage import HOLD_WINDOW, quiescent_flow
from explorer.physics.transient.linearfit import fit_second_order, second_order_response
from explorer.physics.transient.system import FRAME_COLUMNS

__all__ = [
    "DatasheetSpec",
    "Datasheet",
    "REFERENCE_MOOG_SERIES_30",
    "datasheet_jobs",
    "refinement_jobs",
    "serial_runner",
    "build_datasheet",
    "assemble",
    "frequency_response_jobs",
    "Job",
    "history_from_frame",
    "spec_frequencies",
    "spec_bias",
    "headline_table",
    "with_spec",
    "frequency_response",
    "datasheet",
]


def spec_frequencies(spec: DatasheetSpec) -> np.ndarray:
    """The first-round frequency grid [Hz] of ``spec``."""
    if spec.frequencies_Hz is not None:
        return np.sort(np.asarray(spec.frequencies_Hz, dtype=float))
    return log_frequencies(spec.f_min_Hz, spec.f_max_Hz, spec.n_frequencies)


def spec_bias(spec: DatasheetSpec, amplitude: float, stroke: float) -> float:
    """Bias [m] of a sine of ``amplitude`` [m] (``spec.bias_pct``: "auto" or % of stroke)."""
    if spec.bias_pct == "auto":
        return default_bias(amplitude, stroke)
    return float(spec.bias_pct) / 100.0 * stroke


@dataclass(frozen=True)
class Job:
    """One simulation of the datasheet: ``label`` (unique), the system and the test."""

    label: str
    system: object
    test: object
    kind: str
    info: dict = field(default_factory=dict)


Runner = Callable[[list], dict]

_HISTORY_KEYS = ("t", "X", "X_ref", "qv_l", "qv_r")


def serial_runner(jobs: list) -> dict:
    """Run each job here, one after the other: label -> record ``{"success", "message",
    "metrics", "history"}`` (history: SI arrays t, X, X_ref, qv_l, qv_r; only for the jobs
    that need one)."""
    out = {}
    for job in jobs:
        res = simulate(job.system, job.test)
        rec = {
            "success": bool(res.success),
            "message": res.message,
            "metrics": dict(res.metrics),
            "sim_s": float(job.test.duration),
        }
        if res.success and job.kind != "sine":
            h = res.history()
            rec["history"] = {k: np.asarray(h[k]) for k in _HISTORY_KEYS}
        out[job.label] = rec
    return out


def history_from_frame(columns) -> dict:
    """SI history arrays from display-unit frame columns (``TransientResult.to_frame`` names,
    e.g. a stored ``.npz`` of the pipeline)."""
    out = {}
    for col, _src, key, unit in FRAME_COLUMNS:
        if key in _HISTORY_KEYS and col in columns:
            out[key] = np.asarray(columns[col], dtype=float) / F[unit]
    return out


# ---- jobs -----------------------------------------------------------------------------------

#: output samples per period of a sine point at least (the fundamental's trapezoidal Fourier
#: integral over whole periods is exact to rounding for a band-limited signal sampled this
#: finely); low frequencies are sampled no finer than this, so that a 5 Hz point does not store
#: 80 000 samples of 24 columns. The solver's own output step stays the finest.
SINE_SAMPLES_PER_PERIOD = 1000

#: output samples per flow-curve sweep at least: 20 000 per 2 s sweep (0.1 ms) resolves the 1 um
#: threshold band at the sweep's 1 um/ms for a 1 mm stroke
FLOW_SAMPLES_PER_SWEEP = 20000


def _sampled(system, samples: int, span: float):
    """``system`` with its output step coarsened to span/samples [s] where that is coarser than
    the solver's (the output grid only: the integration and its tolerances are unchanged)."""
    dt = span / samples
    if dt <= system.solver.output_step:
        return system
    return system.with_(solver__output_step=dt)


def _pressure_system(system, factor: float):
    if factor == 1.0:
        return system
    return system.with_(operating_point__supply_pressure=system.operating_point.supply_pressure * factor)


def _fr_label(amp_pct, factor, f):
    return f"fr|{amp_pct:g}|{factor:g}|{f:.9g}"


def frequency_response_jobs(
    system, spec: DatasheetSpec, amplitudes_pct, factor: float = 1.0, frequencies=None
) -> list:
    """Sine jobs of the frequency response of ``system`` at each amplitude [% of stroke]."""
    stroke = system.main_stage.max_stroke
    sysf = _pressure_system(system, factor)
    freqs = spec_frequencies(spec) if frequencies is None else np.asarray(frequencies, dtype=float)
    jobs = []
    for a in amplitudes_pct:
        amp = float(a) / 100.0 * stroke
        bias = spec_bias(spec, amp, stroke)
        for f in freqs:
            test = sine_point(f, amp, bias, cycles=spec.cycles, settling_cycles=spec.settling_cycles)
            jobs.append(
                Job(
                    _fr_label(a, factor, f),
                    _sampled(sysf, SINE_SAMPLES_PER_PERIOD, 1.0 / float(f)),
                    test,
                    "sine",
                    {
                        "amplitude_pct": float(a),
                        "amplitude": amp,
                        "bias": bias,
                        "factor": factor,
                        "frequency": float(f),
                    },
                )
            )
    return jobs


def _series(spec):
    """(amplitude_pct, supply factor) of every frequency response of the datasheet."""
    sens = (
        spec.sensitivity_amplitude_pct
        if spec.sensitivity_amplitude_pct is not None
        else spec.small_amplitude_pct
    )
    out = [(float(a), 1.0) for a in spec.amplitudes_pct]
    out += [(float(sens), float(k)) for k in spec.supply_factors if float(k) != 1.0]
    return out


def datasheet_jobs(system, spec: DatasheetSpec = DatasheetSpec()) -> list:
    """First-round jobs: the frequency grid of every series, the steps (and the largest step
    at each supply factor), the flow curve and the leakage holds (at the study's supply). The
    null leakage at each supply is measured on the largest step's last return to zero (after
    motion, as the confirmation's ``q_null_lpm``), not on a hold from rest."""
    stroke = system.main_stage.max_stroke
    # the flow curve first: the longest simulation, so that a pool starts it early
    jobs = [
        Job(
            "flow",
            _sampled(system, FLOW_SAMPLES_PER_SWEEP, spec.sweep_time_s),
            triangle_test(stroke, spec.sweep_time_s),
            "flow",
            {"sweep_time_s": float(spec.sweep_time_s)},
        )
    ]
    for amp_pct, factor in _series(spec):
        jobs += frequency_response_jobs(system, spec, [amp_pct], factor)
    big = max(spec.steps_pct)
    for k in spec.supply_factors:
        sysf = _pressure_system(system, float(k))
        for s in spec.steps_pct:
            if float(k) != 1.0 and s != big:
                continue
            test = StepTest(step=float(s) / 100.0 * stroke, repeats=int(spec.step_repeats))
            jobs.append(
                Job(
                    f"step|{s:g}|{float(k):g}", sysf, test, "step", {"step_pct": float(s), "factor": float(k)}
                )
            )
        positions = spec.leakage_positions_pct if float(k) == 1.0 else ()
        for x in positions:
            test = hold_test(float(x) / 100.0 * stroke)
            jobs.append(
                Job(
                    f"hold|{x:g}|{float(k):g}",
                    sysf,
                    test,
                    "hold",
                    {"position_pct": float(x), "factor": float(k)},
                )
            )
    return jobs


def _fr_points(records, jobs, amp_pct, factor):
    pts = []
    for j in jobs:
        if j.kind == "sine" and j.info["amplitude_pct"] == amp_pct and j.info["factor"] == factor:
            rec = records.get(j.label)
            if rec is None or not rec.get("success"):
                continue
            m = rec["metrics"]
            pts.append(
                (
                    j.info["frequency"],
                    float(m["amplitude_ratio_db"]),
                    float(m["phase_lag_deg"]),
                    float(m.get("phase_lag_shift_deg", math.nan)),
                )
            )
    pts = sorted(dict((p[0], p) for p in pts).values())  # one point a frequency
    return pts


def _trimmed(pts, shift: bool = False):
    """(f, ratio_db, lag unwrapped) up to the lag's 180 deg, and with ``shift`` the crossing-shift
    lag beside it (each within 180 deg of the first-harmonic lag at its frequency)."""
    f = np.array([p[0] for p in pts])
    r = np.array([p[1] for p in pts])
    lag = unwrap_lag(f, [p[2] for p in pts])
    n = trim_at_lag(f, lag)
    if not shift:
        return f[:n], r[:n], lag[:n]
    sh = np.array([p[3] for p in pts], dtype=float)
    sh = sh + 360.0 * np.round((lag - sh) / 360.0)
    return f[:n], r[:n], lag[:n], sh[:n]


#: the frequency grid is refined between two neighbours whose amplitude ratio differs by more
#: than this [dB] or whose lag by more than FAST_LAG_DEG, or where the lag runs backwards or the
#: ratio peaks: there a straight line between the points would hide the curve
FAST_RATIO_DB = 2.0
FAST_LAG_DEG = 15.0
#: refinement rounds for fast changes (each adds at most FAST_POINTS_MAX points a series)
FAST_ROUNDS = 2
FAST_POINTS_MAX = 8
#: hysteresis and threshold are taken at a flow-curve sweep slow enough that halving its rate
#: changes both by less than this fraction (ISO 10770-1 measures them where the dynamics do not
#: count): the sweep time is doubled from the spec's at most SLOW_SWEEP_DOUBLINGS times
SLOW_SWEEP_CHANGE = 0.10
#: (each doubling doubles the longest simulation of the sheet: 3 is up to 8 x the spec's sweep).
#: In closed loop the PID hides the benders' hysteresis at slow rates, so the figure keeps falling
#: (paper's design: 13.2, 9.6, 6.1, 3.7 % at 2, 4, 8, 16 s) and the sheet may say "not yet below"
SLOW_SWEEP_DOUBLINGS = 3
#: a resonance peak above this [dB] is flagged on the datasheet
RESONANCE_FLAG_DB = 3.0
#: the first-harmonic and the crossing-shift lag are both shown where they differ by more [deg]
PHASE_TWO_WAYS_DEG = 2.0


def fast_change_frequencies(frequencies, ratio_db, lag_deg) -> list[float]:
    """Log-midpoints [Hz] of the neighbouring frequencies between which the response changes
    fast (|d ratio| > FAST_RATIO_DB, |d lag| > FAST_LAG_DEG), the lag decreases, or beside the
    ratio's largest point when it is a peak inside the grid; at most FAST_POINTS_MAX, the
    largest changes first."""
    f = np.asarray(frequencies, dtype=float)
    r = np.asarray(ratio_db, dtype=float)
    lag = np.asarray(lag_deg, dtype=float)
    if f.size < 2:
        return []
    score = {}
    for i in range(f.size - 1):
        dr, dl = abs(r[i + 1] - r[i]), lag[i + 1] - lag[i]
        s = max(dr / FAST_RATIO_DB, abs(dl) / FAST_LAG_DEG, 1.5 if dl < 0 else 0.0)
        if s > 1.0:
            score[i] = s
    k = int(np.nanargmax(r)) if np.isfinite(r).any() else -1
    if 0 < k < f.size - 1 and r[k] > max(r[0], 0.0):
        for i in (k - 1, k):
            score[i] = max(score.get(i, 0.0), 1.2)
    pick = sorted(score, key=lambda i: -score[i])[:FAST_POINTS_MAX]
    return sorted(float(math.sqrt(f[i] * f[i + 1])) for i in pick if f[i + 1] / f[i] > 1.005)


def refinement_jobs(system, spec: DatasheetSpec, jobs: list, records: dict, *, fast: bool = False) -> list:
    """Second-round jobs: ``spec.refine`` points inside the brackets of the first -3 dB and
    -90 deg crossings of every series (from the first round's records); with ``fast``, the
    points of :func:`fast_change_frequencies` instead (where the response changes fast between
    the points run so far). Frequencies already run are not repeated."""
    if spec.refine <= 0:
        return []
    out = []
    done = {j.label for j in jobs}
    for amp_pct, factor in _series(spec):
        pts = _fr_points(records, jobs, amp_pct, factor)
        if len(pts) < 2:
            continue
        f, r, lag = _trimmed(pts)
        extra = (
            fast_change_frequencies(f, r, lag) if fast else refinement_frequencies(f, r, lag, n=spec.refine)
        )
        new = [
            j for j in frequency_response_jobs(system, spec, [amp_pct], factor, extra) if j.label not in done
        ]
        out += new
        done |= {j.label for j in new}
    return out


def build_datasheet(
    system,
    spec: DatasheetSpec = DatasheetSpec(),
    runner: Runner = serial_runner,
    *,
    name: str = "",
    reference: dict | None = REFERENCE_MOOG_SERIES_30,
    sweeps_ahead: bool = False,
) -> Datasheet:
    """Run both rounds with ``runner`` and assemble the :class:`Datasheet`.

    ``sweeps_ahead`` (for a runner that runs its jobs in parallel): the slower flow-curve sweeps
    the halving rule may ask for go with the first round, slowest first. Each is one long
    simulation (the 16 s sweep of the paper's design takes about 11 s of one core), so one
    after the other, after everything else, they were most of the sheet's wall time on a
    pool. The rule then takes only those it asks for, so the sheet is the same; the sweeps it
    does not ask for were run for nothing (cached; the pipeline's ``tasks`` count them, the
    sheet's ``n_simulations`` does not). Off (the default), each slower sweep runs only once
    the rule asks for it."""
    jobs = datasheet_jobs(system, spec)
    ahead = (
        [slow_sweep_job(system, spec.sweep_time_s * 2.0**k) for k in range(SLOW_SWEEP_DOUBLINGS, 0, -1)]
        if sweeps_ahead
        else []
    )
    records = dict(runner(ahead + jobs))
    more = refinement_jobs(system, spec, jobs, records)
    if more:
        records.update(runner(more))
        jobs = jobs + more
    # then where the response changes fast between the points (a resonance, a lag that runs
    # backwards), until no line between two points hides the curve or FAST_ROUNDS are spent
    for _ in range(FAST_ROUNDS):
        more = refinement_jobs(system, spec, jobs, records, fast=True)
        if not more:
            break
        records.update(runner(more))
        jobs = jobs + more
    # slower flow-curve sweeps (run ahead, or one at a time here), until halving the rate changes
    # hysteresis and threshold by less than SLOW_SWEEP_CHANGE (or SLOW_SWEEP_DOUBLINGS are spent)
    for _ in range(SLOW_SWEEP_DOUBLINGS):
        sweeps = _sweeps(system, jobs, records)
        if not sweeps or sweeps[-1][1] is None:
            break
        if len(sweeps) >= 2 and _sweep_change(sweeps[-2][1], sweeps[-1][1]) < SLOW_SWEEP_CHANGE:
            break
        job = slow_sweep_job(system, 2.0 * sweeps[-1][0])
        if job.label not in records:
            records.update(runner([job]))
        jobs = jobs + [job]
    return assemble(system, spec, jobs, records, name=name, reference=reference)


def slow_sweep_job(system, sweep_time: float) -> Job:
    """A flow-curve sweep of ``sweep_time`` [s] from -X_max to +X_max (slower than the spec's)."""
    stroke = system.main_stage.max_stroke
    return Job(
        f"flow|{sweep_time:.6g}",
        _sampled(system, FLOW_SAMPLES_PER_SWEEP, sweep_time),
        triangle_test(stroke, sweep_time),
        "flow_slow",
        {"sweep_time_s": float(sweep_time)},
    )


def _sweeps(system, jobs, records) -> list:
    """[(sweep time [s], FlowCurve or None)] of every flow-curve sweep run, slowest last."""
    out = []
    for j in jobs:
        if j.kind not in ("flow", "flow_slow"):
            continue
        rec = records.get(j.label)
        fc = None
        if rec is not None and rec.get("success") and rec.get("history") is not None:
            h = rec["history"]
            fc = flow_curve(h["t"], h["X_ref"], h["X"], system, j.test)
        out.append((float(j.info.get("sweep_time_s", math.nan)), fc))
    return sorted(out, key=lambda x: x[0])


def _sweep_change(fast, slow) -> float:
    """Largest relative change of hysteresis and threshold from the ``fast`` sweep to the
    ``slow`` one (twice as long); inf when either is missing."""
    if fast is None or slow is None:
        return math.inf
    ch = 0.0
    for a, b in ((fast.hysteresis_pct, slow.hysteresis_pct), (fast.threshold_pct, slow.threshold_pct)):
        if not (math.isfinite(a) and math.isfinite(b)):
            return math.inf
        ch = max(ch, abs(b - a) / max(abs(b), 1e-9))
    return ch


# ---- assembly -------------------------------------------------------------------------------


@dataclass
class Datasheet:
    """The datasheet of one design: tables with display units in the column names, the fitted
    transfer function, the JSON summary (:attr:`summary`, the contract) and the
    curves the page draws."""

    name: str
    summary: dict
    frequency_response: pd.DataFrame
    amplitudes: pd.DataFrame
    steps: pd.DataFrame
    step_histories: pd.DataFrame
    flow_curve: pd.DataFrame
    leakage: pd.DataFrame
    sensitivity: pd.DataFrame
    transfer_function: dict
    headline: pd.DataFrame
    reference: dict | None
    n_simulations: int
    simulated_s: float
    failures: list


def _metric(rec, key, default=math.nan):
    if rec is None or not rec.get("success"):
        return default
    v = rec["metrics"].get(key, default)
    return float(v) if isinstance(v, (int, float, np.floating)) else default


def assemble(
    system,
    spec: DatasheetSpec,
    jobs: list,
    records: dict,
    *,
    name: str = "",
    reference: dict | None = REFERENCE_MOOG_SERIES_30,
) -> Datasheet:
    """Tables, transfer function and JSON summary from the records of ``jobs``."""
    stroke = system.main_stage.max_stroke
    p_supply = system.operating_point.supply_pressure
    failures = [
        j.label + ": " + str(records.get(j.label, {}).get("message", "not run"))
        for j in jobs
        if not records.get(j.label, {}).get("success")
    ]
    by_label = {j.label: j for j in jobs}

    # frequency response, per series
    rows, amp_rows, sens_f90 = [], [], {}
    fits = {}
    for amp_pct, factor in _series(spec):
        pts = _fr_points(records, jobs, amp_pct, factor)
        if len(pts) < 2:
            f = r = lag = sh = np.array([])
        else:
            f, r, lag, sh = _trimmed(pts, shift=True)
        f3 = crossing(f, r, -3.0, falling=True) if f.size else math.nan
        f90 = crossing(f, lag, 90.0, falling=False) if f.size else math.nan
        peak = _resonance(f, r)
        why3, why90 = _why_no_crossing(f, r, lag, peak, len(pts))
        two_ways = [
            {"frequency_Hz": float(fi), "phase_lag_deg": float(li), "phase_lag_shift_deg": float(si)}
            for fi, li, si in zip(f, lag, sh)
            if math.isfinite(si) and abs(si - li) > PHASE_TWO_WAYS_DEG
        ]
        amp = amp_pct / 100.0 * stroke
        bias = spec_bias(spec, amp, stroke)
        for fi, ri, li, si in zip(f, r, lag, sh):
            rows.append(
                {
                    "amplitude_pct": amp_pct,
                    "frequency_Hz": float(fi),
                    "amplitude_ratio_db": float(ri),
                    "phase_lag_deg": float(li),
                    "phase_lag_shift_deg": float(si),
                    "amplitude_mm": amp * F["mm"],
                    "bias_mm": bias * F["mm"],
                    "supply_factor": factor,
                }
            )
        if factor == 1.0:
            amp_rows.append(
                {
                    "amplitude_pct": amp_pct,
                    "amplitude_mm": amp * F["mm"],
                    "bias_mm": bias * F["mm"],
                    "f_minus3dB_Hz": f3,
                    "f_minus90deg_Hz": f90,
                    "f_minus3dB_why": why3,
                    "f_minus90deg_why": why90,
                    "peak_db": peak["peak_db"],
                    "peak_Hz": peak["peak_Hz"],
                    "resonance": peak["resonance"],
                    "phase_two_ways": two_ways,
                    "n_points": int(f.size),
                }
            )
            fits[amp_pct] = (f, r, lag)
        if amp_pct == (
            spec.sensitivity_amplitude_pct
            if spec.sensitivity_amplitude_pct is not None
            else spec.small_amplitude_pct
        ):
            sens_f90[factor] = f90
    fr = pd.DataFrame(
        rows,
        columns=[
            "amplitude_pct",
            "frequency_Hz",
            "amplitude_ratio_db",
            "phase_lag_deg",
            "phase_lag_shift_deg",
            "amplitude_mm",
            "bias_mm",
            "supply_factor",
        ],
    )
    amps = pd.DataFrame([{k: v for k, v in a.items() if k != "phase_two_ways"} for a in amp_rows])

    # transfer function fitted to the small-amplitude response
    fit_pct = spec.fit_amplitude_pct if spec.fit_amplitude_pct is not None else spec.small_amplitude_pct
    tf = {
        "omega_n_rad_s": math.nan,
        "zeta": math.nan,
        "dead_time_ms": math.nan,
        "f_n_Hz": math.nan,
        "rms_error": math.nan,
        "amplitude_pct": fit_pct,
        "form": "omega_n^2 exp(-s tau)/(s^2 + 2 zeta omega_n s + omega_n^2)",
    }
    f, r, lag = fits.get(float(fit_pct), (np.array([]),) * 3)
    if f.size >= 3:
        sol = fit_second_order(f, r, lag)
        # a dead time below 1 us is the fit's bound, not a delay (the output step is 10 us)
        tau = sol.dead_time if sol.dead_time >= 1e-6 else 0.0
        tf.update(
            {
                "omega_n_rad_s": sol.omega_n,
                "zeta": sol.zeta,
                "dead_time_ms": tau * F["ms"],
                "f_n_Hz": sol.f_n,
                "rms_error": sol.rms_error,
            }
        )
        g = second_order_response(f, sol.omega_n, sol.zeta, sol.dead_time)
        tf["fit"] = {
            "frequency_Hz": f.tolist(),
            "amplitude_ratio_db": (20 * np.log10(np.abs(g))).tolist(),
            "phase_lag_deg": (-np.degrees(np.unwrap(np.angle(g)))).tolist(),
        }

    # steps
    step_rows, hist = [], []
    for s in spec.steps_pct:
        rec = records.get(f"step|{s:g}|1")
        row = {"step_pct": float(s), "step_mm": float(s) / 100.0 * stroke * F["mm"]}
        for key in (
            "rise_time_ms",
            "overshoot_pct",
            "settling_time_ms",
            "steady_state_error_um",
            "hold_ripple_um",
            "q_null_lpm",
            "q_null_total_lpm",
            "rise_time_ms_first",
            "rise_time_ms_worst",
            "overshoot_pct_worst",
            "hunting_amplitude_um_worst",
        ):
            row[key] = _metric(rec, key)
        step_rows.append(row)
        if rec is not None and rec.get("history") is not None:
            # the last repeat, as the plain metrics (the first is the virgin hysteresis state)
            h = rec["history"]
            rise, _fall, end = by_label[f"step|{s:g}|1"].test.edges()[-1]
            sel = (h["t"] >= rise - 1e-12) & (h["t"] <= end + 1e-12)
            idx = np.nonzero(sel)[0][::10]
            hist.append(
                pd.DataFrame(
                    {
                        "step_pct": float(s),
                        "t_ms": (h["t"][idx] - rise) * F["ms"],
                        "X_ref_mm": h["X_ref"][idx] * F["mm"],
                        "X_mm": h["X"][idx] * F["mm"],
                    }
                )
            )
    steps = pd.DataFrame(step_rows)
    step_hist = (
        pd.concat(hist, ignore_index=True)
        if hist
        else pd.DataFrame(columns=["step_pct", "t_ms", "X_ref_mm", "X_mm"])
    )

    # flow curve
    rec = records.get("flow")
    fc = None
    flow_df = pd.DataFrame(columns=["t_ms", "command_pct", "X_mm", "Q_lpm"])
    if rec is not None and rec.get("history") is not None:
        h = rec["history"]
        test = by_label["flow"].test
        fc = flow_curve(h["t"], h["X_ref"], h["X"], system, test)
        step = max(int(h["t"].size // 4000), 1)
        flow_df = pd.DataFrame(
            {
                "t_ms": h["t"][::step] * F["ms"],
                "command_pct": h["X_ref"][::step] / stroke * 100.0,
                "X_mm": h["X"][::step] * F["mm"],
                "Q_lpm": load_flow(h["X"][::step], system) * F["lpm"],
            }
        )

    # hysteresis and threshold at the slowest sweep run (build_datasheet: slow enough that halving
    # its rate changed them by less than SLOW_SWEEP_CHANGE, or the last doubling allowed)
    sweeps = [(T, c) for T, c in _sweeps(system, jobs, records) if c is not None]
    slow = {"sweep_time_s": spec.sweep_time_s, "fc": fc, "change": math.nan}
    if sweeps:
        T, c = sweeps[-1]
        slow = {
            "sweep_time_s": T,
            "fc": c,
            "change": _sweep_change(sweeps[-2][1], c) if len(sweeps) >= 2 else math.nan,
        }

    # leakage curve: each position held after a ramp from rest (at the study's supply)
    leak_rows, q_rest = [], None
    for j in jobs:
        if j.kind != "hold":
            continue
        rec = records.get(j.label)
        if rec is None or rec.get("history") is None:
            continue
        q = quiescent_flow(rec["history"]["t"], rec["history"], j.system, j.test.duration)
        if j.info["factor"] == 1.0:
            leak_rows.append(
                {
                    "position_pct": j.info["position_pct"],
                    "X_mm": q["X"] * F["mm"],
                    "pilot_lpm": q["pilot"] * F["lpm"],
                    "main_stage_lpm": q["main"] * F["lpm"],
                    "total_lpm": q["total"] * F["lpm"],
                }
            )
        if j.info["position_pct"] == 0.0 and j.info["factor"] == 1.0:
            q_rest = q
    leak = (
        pd.DataFrame(leak_rows).sort_values("position_pct").reset_index(drop=True)
        if leak_rows
        else pd.DataFrame(columns=["position_pct", "X_mm", "pilot_lpm", "main_stage_lpm", "total_lpm"])
    )

    # null leakage at each supply AFTER MOTION: the quiescent flow over the end of the largest
    # step's last return to zero (everything else of the tool, the confirmation's q_null_lpm
    # and the simplified model's comparison, measures it after motion; from rest the valves sit
    # in their virgin state and leak less: 0.30 against 0.49 L/min at 1.3 x supply, paper's design)
    big = max(spec.steps_pct)
    q_null_at = {}
    for k in spec.supply_factors:
        label = f"step|{big:g}|{float(k):g}"
        rec, job = records.get(label), by_label.get(label)
        if job is None or rec is None or not rec.get("success") or rec.get("history") is None:
            continue
        h = rec["history"]
        q_null_at[float(k)] = quiescent_flow(
            h["t"], h, job.system, job.test.duration, window=min(HOLD_WINDOW, job.test.zero_time)
        )
    null_where = (
        f"after the last return to zero of the {big:g} % step "
        f"(mean over the last {min(HOLD_WINDOW, spec_zero_time(spec)) * F['ms']:g} ms of its zero phase)"
    )
    sens_rows = []
    for k in spec.supply_factors:
        k = float(k)
        rec = records.get(f"step|{big:g}|{k:g}")
        q = q_null_at.get(k)
        sens_rows.append(
            {
                "supply_factor": k,
                "supply_pressure_bar": p_supply * k * F["bar"],
                "q_null_pilot_lpm": q["pilot"] * F["lpm"] if q else math.nan,
                "q_null_total_lpm": q["total"] * F["lpm"] if q else math.nan,
                "rise_time_ms": _metric(rec, "rise_time_ms"),
                "f_minus90deg_Hz": sens_f90.get(k, math.nan),
            }
        )
    sens = pd.DataFrame(sens_rows)

    big_rec = records.get(f"step|{big:g}|1")
    q_null_valve = _metric(big_rec, "q_null_lpm")
    q0 = q_null_at.get(1.0)
    summary = {
        "design": name,
        "standard": "in the manner of ISO 10770-1 (virtual bench on the full model)",
        "controller_structure": system.controller.structure,
        "supply_pressure_bar": p_supply * F["bar"],
        "stroke_mm": stroke * F["mm"],
        "amplitudes": [
            {
                k: row[k]
                for k in (
                    "amplitude_pct",
                    "amplitude_mm",
                    "bias_mm",
                    "f_minus3dB_Hz",
                    "f_minus90deg_Hz",
                    "f_minus3dB_why",
                    "f_minus90deg_why",
                    "peak_db",
                    "peak_Hz",
                    "resonance",
                    "phase_two_ways",
                )
            }
            for row in amp_rows
        ],
        "resonances": [
            f"resonance peak +{row['peak_db']:.1f} dB at {row['peak_Hz']:.0f} Hz (±{row['amplitude_pct']:g} %)"
            for row in amp_rows
            if row["resonance"]
        ],
        "hysteresis_pct": slow["fc"].hysteresis_pct if slow["fc"] else math.nan,
        "threshold_pct": slow["fc"].threshold_pct if slow["fc"] else math.nan,
        "hysteresis_sweep_time_s": slow["sweep_time_s"],
        "hysteresis_halving_change_pct": slow["change"] * 100.0,
        "hysteresis_converged": bool(slow["change"] < SLOW_SWEEP_CHANGE),
        "hysteresis_fast_sweep_pct": fc.hysteresis_pct if fc else math.nan,
        "threshold_fast_sweep_pct": fc.threshold_pct if fc else math.nan,
        "q_null_lpm": q_null_valve,
        "q_null_pilot_lpm": q0["pilot"] * F["lpm"] if q0 else math.nan,
        "quiescent_flow_max_lpm": float(
            np.nanmax([*leak["total_lpm"], q0["total"] * F["lpm"] if q0 else math.nan])
        )
        if len(leak) or q0
        else math.nan,
        "quiescent_flow_null_lpm": q0["total"] * F["lpm"] if q0 else math.nan,
        "q_null_measured": null_where,
        "q_null_pilot_at_rest_lpm": q_rest["pilot"] * F["lpm"] if q_rest else math.nan,
        "quiescent_flow_null_at_rest_lpm": q_rest["total"] * F["lpm"] if q_rest else math.nan,
        "flow_gain_null_lpm_per_mm": fc.flow_gain_null * F["lpm"] / F["mm"] if fc else math.nan,
        "flow_gain_mid_lpm_per_mm": fc.flow_gain_mid * F["lpm"] / F["mm"] if fc else math.nan,
        "rated_flow_lpm": fc.rated_flow * F["lpm"] if fc else math.nan,
        "linearity_error_pct": fc.linearity_pct if fc else math.nan,
        "symmetry_error_pct": fc.symmetry_pct if fc else math.nan,
        "flow_curve_sweep_time_s": spec.sweep_time_s,
        "rise_time_ms": [
            {
                "step_pct": r_["step_pct"],
                "step_mm": r_["step_mm"],
                "rise_time_ms": r_["rise_time_ms"],
                "rise_time_ms_first": r_["rise_time_ms_first"],
                "rise_time_ms_worst": r_["rise_time_ms_worst"],
                "overshoot_pct": r_["overshoot_pct"],
            }
            for r_ in step_rows
        ],
        "step_repeats": spec.step_repeats,
        "transfer_function": {k: v for k, v in tf.items() if k != "fit"},
        "supply_sensitivity": sens_rows,
        "reference": reference,
        "n_simulations": len(jobs),
        "simulated_s": float(sum(j.test.duration for j in jobs)),
        "failures": failures,
    }
    headline = headline_table(summary)
    return Datasheet(
        name,
        summary,
        fr,
        amps,
        steps,
        step_hist,
        flow_df,
        leak,
        sens,
        tf,
        headline,
        reference,
        len(jobs),
        summary["simulated_s"],
        failures,
    )


def _resonance(f, r) -> dict:
    """The largest amplitude ratio of a series, its frequency, and whether it is a resonance
    peak: above RESONANCE_FLAG_DB and not at the grid's lowest frequency."""
    if not len(f) or not np.isfinite(r).any():
        return {"peak_db": math.nan, "peak_Hz": math.nan, "resonance": False}
    k = int(np.nanargmax(r))
    pk = float(r[k])
    return {"peak_db": pk, "peak_Hz": float(f[k]), "resonance": bool(pk > RESONANCE_FLAG_DB and k > 0)}


def _why_no_crossing(f, r, lag, peak: dict, n_run: int) -> tuple[str, str]:
    """Why the -3 dB and the -90 deg frequencies are missing ('' where they were found)."""
    if len(f) < 2:
        why = f"not measured: {n_run} frequency point(s) succeeded, at least 2 are needed"
        return why, why
    top = f"{float(np.max(f)):.4g} Hz"
    pk = f": peaks +{peak['peak_db']:.1f} dB at {peak['peak_Hz']:.0f} Hz" if peak["resonance"] else ""
    why3 = why90 = ""
    if not math.isfinite(crossing(f, r, -3.0, falling=True)):
        why3 = (
            f"already below -3 dB at the lowest frequency {float(f[0]):.4g} Hz"
            if r[0] <= -3.0
            else f"never 3 dB below up to {top}{pk}"
        )
    if not math.isfinite(crossing(f, lag, 90.0, falling=False)):
        why90 = (
            f"already above 90° lag at the lowest frequency {float(f[0]):.4g} Hz"
            if lag[0] >= 90.0
            else f"the lag stays below 90° up to {top} (largest {float(np.max(lag)):.0f}°)"
        )
    return why3, why90


def headline_table(summary: dict) -> pd.DataFrame:
    """The headline figures with units (and the reference valve's where it quotes one)."""
    ref = summary.get("reference") or {}
    rows = []
    notes = {}
    for a in summary["amplitudes"]:
        bias = f" about {a['bias_mm']:g} mm" if a["bias_mm"] else " about null"
        if a.get("resonance"):
            label = f"RESONANCE PEAK at ±{a['amplitude_pct']:g} %{bias}"
            rows.append((label, a["peak_db"], "dB", None))
            notes[label] = f"at {a['peak_Hz']:.0f} Hz: above +{RESONANCE_FLAG_DB:g} dB"
        label = f"-3 dB frequency at ±{a['amplitude_pct']:g} %{bias}"
        rows.append((label, a["f_minus3dB_Hz"], "Hz", None))
        notes[label] = a.get("f_minus3dB_why", "")
        label = f"-90° frequency at ±{a['amplitude_pct']:g} %{bias}"
        rows.append((label, a["f_minus90deg_Hz"], "Hz", None))
        notes[label] = a.get("f_minus90deg_why", "")
    for s in summary["rise_time_ms"]:
        is_big = s["step_pct"] == max(x["step_pct"] for x in summary["rise_time_ms"])
        rows.append(
            (
                f"rise time (90 %) of a {s['step_pct']:g} % step (last of {summary['step_repeats']})",
                s["rise_time_ms"],
                "ms",
                ref.get("rise_time_ms") if is_big else None,
            )
        )
    rows += [
        (
            f"pilot leakage at null (both piezo-valves), after the steps, {summary['supply_pressure_bar']:.4g} bar",
            summary["q_null_pilot_lpm"],
            "L/min",
            ref.get("pilot_leakage_lpm"),
        ),
        ("pilot leakage at null per valve, after the steps", summary["q_null_lpm"], "L/min", None),
        (
            "quiescent flow at null (pilot + main-stage clearance), after the steps",
            summary["quiescent_flow_null_lpm"],
            "L/min",
            None,
        ),
        (
            "pilot leakage at null (both piezo-valves), at rest before any motion",
            summary.get("q_null_pilot_at_rest_lpm", math.nan),
            "L/min",
            None,
        ),
        ("largest quiescent flow over the stroke", summary["quiescent_flow_max_lpm"], "L/min", None),
        ("rated flow (X_max, no load)", summary["rated_flow_lpm"], "L/min", None),
        ("flow gain at null", summary["flow_gain_null_lpm_per_mm"], "L/min/mm", None),
        ("flow gain at mid-stroke", summary["flow_gain_mid_lpm_per_mm"], "L/min/mm", None),
        ("linearity error", summary["linearity_error_pct"], "% of rated flow", None),
        ("symmetry error", summary["symmetry_error_pct"], "%", None),
        (
            f"hysteresis (slow sweep of {summary.get('hysteresis_sweep_time_s', math.nan):g} s over the stroke)",
            summary["hysteresis_pct"],
            "% of rated command",
            None,
        ),
        (
            f"threshold (slow sweep of {summary.get('hysteresis_sweep_time_s', math.nan):g} s)",
            summary["threshold_pct"],
            "% of rated command",
            None,
        ),
        (
            f"hysteresis at the fast sweep of {summary['flow_curve_sweep_time_s']:g} s (the loop's following lag included)",
            summary.get("hysteresis_fast_sweep_pct", math.nan),
            "% of rated command",
            None,
        ),
        ("equivalent 2nd order: natural frequency", summary["transfer_function"]["f_n_Hz"], "Hz", None),
        ("equivalent 2nd order: damping ratio", summary["transfer_function"]["zeta"], "", None),
        ("equivalent 2nd order: dead time", summary["transfer_function"]["dead_time_ms"], "ms", None),
    ]
    if ref.get("supply_pressure_bar") is not None:
        rows.insert(0, ("supply pressure", summary["supply_pressure_bar"], "bar", ref["supply_pressure_bar"]))
    df = pd.DataFrame(rows, columns=["figure", "value", "unit", "reference"])
    ch = summary.get("hysteresis_halving_change_pct", math.nan)
    for fig in df["figure"]:
        if fig.startswith(("hysteresis (slow", "threshold (slow")) and math.isfinite(ch):
            notes[fig] = f"halving the sweep rate changed hysteresis and threshold by {ch:.1f} % at most" + (
                ""
                if summary.get("hysteresis_converged")
                else f" (not yet below {SLOW_SWEEP_CHANGE * 100:g} %)"
            )
    df["note"] = [
        _headline_note(fig, v, notes.get(fig, ""), summary) for fig, v in zip(df["figure"], df["value"])
    ]
    if ref:
        df = df.rename(columns={"reference": "reference valve"})
    else:
        df = df.drop(columns=["reference"])
    return df


def _headline_note(figure: str, value, note: str, summary: dict) -> str:
    """The note beside a headline figure: the given one, or for a missing value ("–") why."""
    if note:
        return note
    if isinstance(value, (int, float)) and math.isfinite(value):
        return ""
    failed = summary.get("failures") or []
    if "dead time" in figure or "equivalent 2nd order" in figure:
        return "not fitted: fewer than 3 points of the small-amplitude response"
    if any(w in figure for w in ("flow", "hysteresis", "threshold", "linearity", "symmetry")):
        fl = [x for x in failed if x.startswith("flow")]
        return f"the flow-curve sweep failed ({fl[0]})" if fl else "no flow curve: the sweep was not run"
    if "rise time" in figure:
        return "never reached 90 % of the step within its hold"
    if "leakage" in figure or "quiescent" in figure:
        return "no hold or step record to measure it on" + (f" ({failed[0]})" if failed else "")
    return "not computed" + (f" ({failed[0]})" if failed else "")


def spec_zero_time(spec: DatasheetSpec) -> float:
    """Zero phase [s] of the datasheet's steps (:class:`StepTest`'s default)."""
    return float(StepTest(step=1e-3, repeats=int(spec.step_repeats)).zero_time)


def with_spec(spec: DatasheetSpec, **kw) -> DatasheetSpec:
    """Copy of ``spec`` with fields replaced."""
    return replace(spec, **kw)


# ---- API ------------------------------------------------------------------------------------


def _study_spec(study) -> DatasheetSpec:
    settings = getattr(study, "datasheet", None)
    return settings.spec if settings is not None else DatasheetSpec()


def _amplitude_pct(a, stroke: float) -> float:
    """An amplitude in % of the stroke: a number [%], "25 %" or a length ("0.25 mm")."""
    if not isinstance(a, str):
        return float(a)
    text = a.strip()
    if text.endswith("%"):
        return float(text[:-1])
    return 100.0 * parse_quantity(text, "m", "amplitudes") / stroke


def frequency_response(
    study,
    design,
    amplitudes=None,
    frequencies=None,
    *,
    refine: int | None = None,
    runner: Runner = serial_runner,
) -> pd.DataFrame:
    """Frequency response of one design: one row per (amplitude, frequency) with
    amplitude_pct, frequency_Hz, amplitude_ratio_db, phase_lag_deg (unwrapped, trimmed where it
    passes 180 deg), amplitude_mm, bias_mm, supply_factor; the -3 dB and -90 deg frequencies per
    amplitude in ``.attrs["amplitudes"]`` (a DataFrame).

    amplitudes: % of the stroke, or "25 %" / a length "0.25 mm" (default the study's [datasheet] or
    5, 25, 90); frequencies [Hz] or "50 Hz"
    (default the study's grid); refine: points added inside each crossing's bracket (default
    the study's, 3)."""
    _des, _rec, system = design_system(study, design)
    spec = _study_spec(study)
    kw = {"supply_factors": (1.0,), "sensitivity_amplitude_pct": None, "fit_amplitude_pct": None}
    if amplitudes is not None:
        kw["amplitudes_pct"] = tuple(_amplitude_pct(a, study.main_stage.max_stroke) for a in amplitudes)
    if frequencies is not None:
        kw["frequencies_Hz"] = tuple(
            parse_quantity(f, "Hz", "frequencies") if isinstance(f, str) else float(f) for f in frequencies
        )
    if refine is not None:
        kw["refine"] = int(refine)
    spec = replace(spec, **kw)
    jobs = [j for a in spec.amplitudes_pct for j in frequency_response_jobs(system, spec, [a])]
    records = dict(runner(jobs))
    more = refinement_jobs(system, spec, jobs, records)
    if more:
        records.update(runner(more))
    ds = assemble(system, spec, jobs + more, records)
    out = ds.frequency_response
    out.attrs["amplitudes"] = ds.amplitudes
    return out


def datasheet(
    study, design, *, spec: DatasheetSpec | None = None, runner: Runner = serial_runner
) -> Datasheet:
    """The :class:`Datasheet` of one design (its tables are pandas DataFrames: frequency_response,
    amplitudes, steps, step_histories, flow_curve, leakage, sensitivity, headline; ``summary``
    the JSON summary). ``spec`` defaults to the study's [datasheet] (or the defaults)."""
    des, _rec, system = design_system(study, design)
    settings = getattr(study, "datasheet", None)
    reference = settings.reference if settings is not None else REFERENCE_MOOG_SERIES_30
    return build_datasheet(system, spec or _study_spec(study), runner, name=des.label, reference=reference)
