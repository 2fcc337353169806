"""Regenerate the numbers that README.md and docs/*.md quote.

A number in the docs is a marked span, invisible when rendered:

    <!-- num:NAME -->value<!-- /num -->

(a span may cover several lines: a console transcript or a table). Each NAME belongs to one
group of :data:`GROUPS`, a function that measures it: a run of the paper study, the paper's
design through both models, its datasheet, the tuning of one design, the best yields, the
default test run, the pipeline benchmark.

    python docs/build_numbers.py                  # measure every group, fill every span
    python docs/build_numbers.py paper model      # only these groups (the others keep their value)
    python docs/build_numbers.py --fill           # no measurement: spans from docs/numbers.json
    python docs/build_numbers.py --check          # exit 1 if a span is unknown or differs

The values are kept in ``docs/numbers.json`` (name -> value, with the group, the date and the
machine's CPU count of the measurement), so that a group can be remeasured alone; the tests
(tests/test_readme.py) check that every span names a number a group makes and holds the value
kept there, without remeasuring. Timings are wall times on the machine that ran this script:
machines here are shared, so read them as an order of magnitude and compare ratios.
Run it from the repository root with the package importable (PYTHONPATH or an install).
"""

from __future__ import annotations

import csv
import datetime
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
STORE = DOCS / "numbers.json"
PAPER = ROOT / "studies" / "paper.toml"
SPAN = re.compile(r"<!-- num:([A-Za-z0-9_]+) -->(.*?)<!-- /num -->", re.S)

#: the paper's own design (its Table 3), with its own pre-compression (the fail-safe value, eq 34)
PAPER_DESIGN = {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08", "x0": "fail-safe"}


def doc_files() -> list[Path]:
    """README.md and every docs/*.md (not docs/_incoming/)."""
    return [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]


def spans(text: str) -> list[tuple[str, str]]:
    """(name, value) of every marked span of ``text``, in order (``NAME``, the form's own
    placeholder in the docs that describe it, is none)."""
    return [(m.group(1), m.group(2)) for m in SPAN.finditer(text) if m.group(1) != "NAME"]


def fill(text: str, values: dict) -> str:
    """``text`` with every span whose name is in ``values`` set to that value."""

    def sub(m):
        name = m.group(1)
        return f"<!-- num:{name} -->{values[name]}<!-- /num -->" if name in values else m.group(0)

    return SPAN.sub(sub, text)


def g3(x, digits=3) -> str:
    """``x`` to ``digits`` significant digits, in plain notation (3417.3 -> "3420", 0.01734 -> "0.0173")."""
    x = float(x)
    if x != x:
        return "NaN"
    if x == 0:
        return "0"
    mag = math.floor(math.log10(abs(x)))
    if mag >= digits - 1:
        return f"{round(x, -(mag - digits + 1)):.0f}"
    return f"{x:.{digits - 1 - mag}f}"


def secs(x) -> str:
    """A wall time [s]: whole seconds from 10 s, one decimal below."""
    return f"{x:.0f}" if x >= 10 else f"{x:.1f}"


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p)
    return env


def _cli(*args, cwd=ROOT) -> tuple[float, str, int]:
    t = time.perf_counter()
    r = subprocess.run(
        [sys.executable, "-m", "explorer.cli", *map(str, args)],
        cwd=cwd,
        env=_env(),
        capture_output=True,
        text=True,
    )
    return time.perf_counter() - t, r.stdout, r.returncode


# --- the paper study ---------------------------------------------------------------------------


def _essential_console(out: str) -> str:
    """The console lines the README shows: the study, the sweep's counts, the confirmation's
    table, the recommended design's failed requirements, the recommendation, its warning and
    the end line (the requirements in force, the other designs' failures, the optimiser's
    answer, the files and the timings are left to docs/outputs.md and the report)."""
    records: list[list[str]] = []
    for line in out.splitlines():
        if line.startswith("  ") and records:
            records[-1].append(line)  # a continuation line
        else:
            records.append([line])
    keep, in_table, failures, shown = [], False, 0, False
    for rec in records:
        head = rec[0]
        if head.startswith("confirmed_status"):
            in_table = True
        elif in_table and head.startswith(("failed_requirements", "optimiser", "recommendation")):
            in_table = False
        if in_table:
            if shown:  # the table's further blocks of columns: in confirmed.csv
                continue
            shown = True
            # the table's first block: its header and first rows (the rest is in confirmed.csv)
            block = list(rec)
            if "" in (line.strip() for line in block):
                block = block[: [line.strip() for line in block].index("")]
            keep += block[: 1 + TABLE_ROWS]
            if len(block) > 1 + TABLE_ROWS:
                keep.append(f"... {len(block) - 1 - TABLE_ROWS} more rows, and more columns: confirmed.csv")
            continue
        elif head.startswith("failed_requirements of rank"):
            failures += 1
            if failures == 1:  # the first row of the table: the recommended design
                keep += rec
        elif head.startswith(
            ("study ", "confirmed the ", "recommendation", "warning:", "completed", "No design meets")
        ):
            keep += rec
        elif " meets every requirement (" in head:  # the search's answer, first after the tables
            keep += rec
        elif " design points, " in head:
            keep += rec
    return "\n".join(line.rstrip() for line in keep)


#: rows of the confirmation table the README shows (the rest: confirmed.csv)
TABLE_ROWS = 6


def _row_design(r: dict) -> dict:
    return {
        "bender": r["bender"],
        "A_r0": g3(r["A_r0_mm2"], 4),
        "d": g3(r["d_mm"], 3),
        "x0": g3(r["x0_mm"] * 1e3, 3),
    }


def _family(column: str) -> str:
    """A column's name with its test written ``<test>``: ``rise_time_ms_at_<test>_max``."""
    return re.sub(r"_at_[0-9.]+(mm|Hz)", "_at_<test>", column)


def paper_numbers() -> dict:
    """A fresh run of studies/paper.toml (compiled code cached), then a rerun with nothing changed."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "paper"
        study = PAPER.relative_to(ROOT)  # as the README's command names it
        wall, console, rc = _cli("run", study, "--out", out)
        if rc not in (0, 5, 6):  # a run that completes: a design meets (0), or none does (5, 6)
            raise SystemExit(f"explorer run exited {rc}:\n{console}")
        rerun, _, _ = _cli("run", study, "--out", out)
        rec = json.loads((out / "recommendation.json").read_text())
        with open(out / "confirmed.csv", newline="") as f:
            confirmed = list(csv.DictReader(f))
        with open(out / "ranked.csv", newline="") as f:
            ranked_cols = next(csv.reader(f))
        n_cache = len(list((out / "cache").glob("*.json")))
        families = set()
        for name in ("ranked.csv", "confirmed.csv", "bands.csv", "requirements.csv"):
            with open(out / name, newline="") as f:
                families |= {_family(c) for c in next(csv.reader(f))}
        m = re.search(r"(\d+) design points, (\d+) feasible", console)
        timings = re.search(r"^timings: (.*?)total ([0-9.]+) s", console, re.S | re.M)
        essential = _essential_console(console.replace(str(out), "results/paper"))
    d = rec["design"]
    ref = rec["reference_designs"][0]
    by_rank = {int(r["rank"]): r for r in confirmed}
    rec_row = by_rank[int(d["rank"])]
    ref_row = by_rank[int(ref["rank"])]
    des = _row_design(d)
    return {
        "paper_console": "\n```text\n" + essential + "\n```\n",
        "paper_points": m.group(1),
        "paper_feasible": m.group(2),
        "paper_run_s": secs(wall),
        "paper_rerun_s": secs(rerun),
        "paper_run_total_s": secs(float(timings.group(2))) if timings else secs(wall),
        "paper_cache_records": str(n_cache),
        "rec_bender": des["bender"],
        "rec_A_r0_mm2": des["A_r0"],
        "rec_d_mm": des["d"],
        "rec_x0_um": des["x0"],
        "rec_yield_pct": g3(100 * d["yield"], 2),
        "rec_yield_band_pct": f"{g3(100 * d['yield_remnant_max'], 2)}–{g3(100 * d['yield_no_remnant'], 2)}",
        "rec_stroke_margin_um": g3(d["stroke_margin_um"], 3),
        "rec_stroke_p05_um": g3(d["stroke_margin_p05_um"], 2),
        "rec_qvr_lpm": g3(d["qvr_max_lpm"], 4),
        "rec_checks": f"{rec_row['n_met']} of {rec_row['n_requirements']}",
        "rec_failed": rec_row["failed_requirements"] or "none",
        "ref_yield_pct": g3(100 * ref["yield"], 2),
        "ref_checks_failed": str(int(ref_row["n_requirements"]) - int(ref_row["n_met"])),
        "n_checks": rec_row["n_requirements"],
        "confirmed_columns": str(len(confirmed[0])),
        "ranked_columns": str(len(ranked_cols)),
        "column_families": json.dumps(sorted(families)),
    }


# --- the paper's design through both models -----------------------------------------------------


def model_numbers() -> dict:
    """The paper's design (Table 3) through the simplified model and the full model's tests."""
    sys.path.insert(0, str(ROOT))
    import explorer

    study = explorer.load_study(PAPER)
    e = explorer.evaluate(study, **PAPER_DESIGN)
    step = explorer.simulate(study, PAPER_DESIGN, explorer.StepTest(step="1 mm")).metrics
    s50 = explorer.simulate(
        study, PAPER_DESIGN, explorer.SineTest(frequency="50 Hz", amplitude="1 mm")
    ).metrics
    s100 = explorer.simulate(
        study, PAPER_DESIGN, explorer.SineTest(frequency="100 Hz", amplitude="1 mm")
    ).metrics
    t = time.perf_counter()
    explorer.simulate(study, PAPER_DESIGN, explorer.StepTest(step="1 mm", repeats=1))
    step_wall = time.perf_counter() - t
    return {
        "t3_x_max_mm": f"{e['x_max_mm']:.5f}",
        "t3_x0_mm": f"{e['x0_mm']:.5f}",
        "t3_qvr_lpm": f"{e['qvr_max_lpm']:.3f}",
        "t3_p_l_bar": f"{e['p_l_bar']:.1f}",
        "t3_p_r_bar": f"{e['p_r_bar']:.1f}",
        "t3_F_flow0_N": f"{e['F_flow0_N']:.1f}",
        "t3_Q_max_lpm": f"{e['Q_max_lpm']:.1f}",
        "t3_q_null_lpm": f"{e['q_null_lpm']:.4f}",
        "t3_stroke_margin_um": g3(e["stroke_margin_um"], 3),
        "step1_rise_ms": g3(step["rise_time_ms"], 2),
        "step1_overshoot_pct": g3(step["overshoot_pct"], 2),
        "step1_x_open_mm": f"{step['x_open_max_mm']:.4f}",
        "step1_v_max_mps": f"{step['v_max_mps']:.3f}",
        "step1_qv_max_lpm": f"{step['qv_max_lpm']:.2f}",
        "step1_q_null_lpm": f"{step['q_null_lpm']:.4f}",
        "sine50_db": f"{s50['amplitude_ratio_db']:.1f}",
        "sine50_lag_deg": f"{s50['phase_lag_deg']:.0f}",
        "sine100_db": f"{s100['amplitude_ratio_db']:.1f}",
        "sine100_lag_deg": f"{s100['phase_lag_deg']:.0f}",
        "sine100_amp_mm": f"{s100['X_amplitude_mm']:.2f}",
        "step1_wall_ms": g3(step_wall * 1e3, 2),
    }


# --- the paper design's datasheet ---------------------------------------------------------------


def datasheet_numbers() -> dict:
    """``explorer datasheet studies/paper.toml --Ar0 0.1 --d 1 --bender CMBR08``: its headline table."""
    with tempfile.TemporaryDirectory() as tmp:
        wall, out, rc = _cli(
            "datasheet", PAPER, "--Ar0", "0.1", "--d", "1", "--bender", "CMBR08", "--out", tmp
        )
        if rc != 0:
            raise SystemExit(f"explorer datasheet exited {rc}:\n{out}")
        with open(Path(tmp) / "headline.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        summary = json.loads((Path(tmp) / "datasheet.json").read_text())
        with open(Path(tmp) / "supply_sensitivity.csv", newline="") as f:
            supply = list(csv.DictReader(f))
    lines = ["| figure | value | unit | reference valve |", "|---|---:|---|---:|"]
    for r in rows:
        v = r["value"]
        try:
            v = g3(float(v), 3)
        except ValueError:
            pass
        ref = r.get("reference valve", "")
        try:
            ref = g3(float(ref), 3) if ref else ""
        except ValueError:
            pass
        lines.append(f"| {r['figure']} | {v} | {r['unit']} | {ref} |")
    factors = " / ".join(f"{float(r['supply_factor']):g}" for r in supply)

    def col(key, digits=2):
        return " / ".join(g3(r[key], digits) for r in supply)

    lines.append(
        f"| supply {factors} ×: pilot leakage at null (both valves), after the steps | {col('q_null_pilot_lpm')} | L/min | |"
    )
    lines.append(f"| supply {factors} ×: rise time of the 100 % step | {col('rise_time_ms')} | ms | |")
    lines.append(f"| supply {factors} ×: −90° frequency at ±5 % | {col('f_minus90deg_Hz', 3)} | Hz | |")
    return {
        "ds_headline": "\n" + "\n".join(lines) + "\n",
        "ds_wall_s": secs(wall),
        "ds_simulations": str(summary["n_simulations"]),
        "ds_valve_time_s": g3(summary["simulated_s"], 3),
    }


# --- tuning one design -----------------------------------------------------------------------


def tuning_numbers() -> dict:
    """``explorer.tune`` on the paper's design with the defaults of ``[tuning]``."""
    sys.path.insert(0, str(ROOT))
    import explorer

    study = explorer.load_study(PAPER).replace(tuning={"mode": "auto"})
    t = time.perf_counter()
    tab = explorer.tune(study, PAPER_DESIGN)
    wall = time.perf_counter() - t
    fixed = tab[tab["controller"] == "fixed"].iloc[0]
    auto = tab[tab["controller"] == "auto"].iloc[0]
    return {
        "tune_K_p": g3(auto["K_p_V_per_mm"], 3),
        "tune_K_I": g3(auto["K_I_V_per_mm_s"], 3),
        "tune_K_D": g3(auto["K_D_V_s_per_mm"], 3),
        "tune_N": g3(auto["filter_coefficient_per_s"], 3),
        "tune_anti_windup": str(auto["anti_windup"]),
        "tune_simulations": str(int(auto["simulations"])),
        "tune_worst_rise_ms": g3(auto["worst_rise_time_ms"], 2),
        "tune_fixed_worst_rise_ms": g3(fixed["worst_rise_time_ms"], 3),
        "tune_meets": "meets" if bool(auto["meets_step_requirements"]) else "does not meet",
        "tune_wall_s": secs(wall),
    }


# --- the best yields of two studies under their tolerances --------------------------------------

#: (name, study file, [tolerances] overrides) of the robust.md table
_YIELD_CASES = (
    ("yield_paper", "paper.toml", {}),
    ("yield_paper_no_null", "paper.toml", {"q_null_max": False}),
    (
        "yield_paper_no_null_5pct",
        "paper.toml",
        {
            "q_null_max": False,
            "L_max": {"rel_sd": 0.05},
            "F_b_max": {"rel_sd": 0.05},
            "k_rb": {"rel_sd": 0.05},
        },
    ),
    ("yield_large", "large_spool.toml", {}),
    ("yield_large_no_null", "large_spool.toml", {"q_null_max": False}),
)


def yield_numbers() -> dict:
    """The best yield over every feasible design of the paper study and of studies/large_spool.toml,
    with the default tolerances and with the null-leakage check or the bender spreads changed."""
    sys.path.insert(0, str(ROOT))
    import explorer

    out = {}
    for name, file, tolerances in _YIELD_CASES:
        study = explorer.load_study(ROOT / "studies" / file)
        if tolerances:
            study = study.replace(tolerances=tolerances)
        ranked = explorer.run_study(study).ranked
        y = explorer.yield_(study, ranked, attribution=False)
        out[name] = (
            f"{float(y['yield'].max()):.2f}"
            if float(y["yield"].max()) < 0.995
            else f"{float(y['yield'].max()):.3f}"
        )
    return out


# --- the default test run ------------------------------------------------------------------------


def tests_numbers() -> dict:
    """The wall time of the default ``python -m pytest`` (the fast set) and what it ran."""
    t = time.perf_counter()
    r = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"],
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - t
    m = re.search(r"(\d+) passed", r.stdout)
    if r.returncode != 0 or not m:
        raise SystemExit(f"pytest exited {r.returncode}:\n{r.stdout[-3000:]}")
    return {"pytest_fast_s": secs(wall), "pytest_fast_passed": m.group(1)}


# --- the pipeline benchmark -------------------------------------------------------------------


def bench_numbers() -> dict:
    """``python benchmarks/bench_pipeline.py``: its summary lines."""
    r = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "bench_pipeline.py")],
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        raise SystemExit(f"bench_pipeline failed:\n{r.stdout}\n{r.stderr}")
    out = r.stdout

    def num(pattern):
        m = re.search(pattern, out)
        if not m:
            raise SystemExit(f"bench_pipeline: no {pattern!r} in\n{out}")
        return float(m.group(1))

    return {
        "bench_cold_s": secs(num(r"cold end to end .*?: ([0-9.]+) s")),
        "bench_install_s": secs(num(r"first run after an install, compiling the kernels: ([0-9.]+) s")),
        "bench_speedup": g3(num(r"paper study end to end: ([0-9.]+)x"), 2),
        "bench_speedup_heavy": g3(num(r"top 40 x 6 tests end to end: ([0-9.]+)x"), 2),
        "bench_rerun_s": secs(num(r"rerun with nothing changed: ([0-9.]+) s")),
        "bench_once_s": secs(num(r"end to end [0-9.]+ s vs ([0-9.]+) s")),
    }


#: group -> (function, the names it makes)
GROUPS = {
    "paper": (
        paper_numbers,
        (
            "paper_console",
            "paper_points",
            "paper_feasible",
            "paper_run_s",
            "paper_rerun_s",
            "paper_run_total_s",
            "paper_cache_records",
            "rec_bender",
            "rec_A_r0_mm2",
            "rec_d_mm",
            "rec_x0_um",
            "rec_yield_pct",
            "rec_yield_band_pct",
            "rec_stroke_margin_um",
            "rec_stroke_p05_um",
            "rec_qvr_lpm",
            "rec_checks",
            "rec_failed",
            "ref_yield_pct",
            "ref_checks_failed",
            "n_checks",
            "confirmed_columns",
            "ranked_columns",
            "column_families",
        ),
    ),
    "model": (
        model_numbers,
        (
            "t3_x_max_mm",
            "t3_x0_mm",
            "t3_qvr_lpm",
            "t3_p_l_bar",
            "t3_p_r_bar",
            "t3_F_flow0_N",
            "t3_Q_max_lpm",
            "t3_q_null_lpm",
            "t3_stroke_margin_um",
            "step1_rise_ms",
            "step1_overshoot_pct",
            "step1_x_open_mm",
            "step1_v_max_mps",
            "step1_qv_max_lpm",
            "step1_q_null_lpm",
            "sine50_db",
            "sine50_lag_deg",
            "sine100_db",
            "sine100_lag_deg",
            "sine100_amp_mm",
            "step1_wall_ms",
        ),
    ),
    "datasheet": (datasheet_numbers, ("ds_headline", "ds_wall_s", "ds_simulations", "ds_valve_time_s")),
    "tuning": (
        tuning_numbers,
        (
            "tune_K_p",
            "tune_K_I",
            "tune_K_D",
            "tune_N",
            "tune_anti_windup",
            "tune_simulations",
            "tune_worst_rise_ms",
            "tune_fixed_worst_rise_ms",
            "tune_meets",
            "tune_wall_s",
        ),
    ),
    "yield": (yield_numbers, tuple(name for name, _, _ in _YIELD_CASES)),
    "tests": (tests_numbers, ("pytest_fast_s", "pytest_fast_passed")),
    "bench": (
        bench_numbers,
        (
            "bench_cold_s",
            "bench_install_s",
            "bench_speedup",
            "bench_speedup_heavy",
            "bench_rerun_s",
            "bench_once_s",
        ),
    ),
}

#: every name a group makes -> its group
KNOWN = {name: group for group, (_, names) in GROUPS.items() for name in names}


def load_store() -> dict:
    return json.loads(STORE.read_text(encoding="utf-8")) if STORE.is_file() else {}


def check(store: dict) -> list[str]:
    """Problems: a span naming no known number, or differing from the stored value."""
    problems = []
    for path in doc_files():
        for name, value in spans(path.read_text(encoding="utf-8")):
            where = path.relative_to(ROOT)
            if name not in KNOWN:
                problems.append(f"{where}: num:{name} is made by no group of docs/build_numbers.py")
            elif name not in store:
                problems.append(f"{where}: num:{name} has never been measured (docs/numbers.json)")
            elif store[name]["value"] != value:
                problems.append(
                    f"{where}: num:{name} is {value!r}, docs/numbers.json has {store[name]['value']!r}"
                )
    return problems


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "-h" in argv or "--help" in argv:
        print(__doc__)
        return 0
    unknown = [a for a in argv if a.startswith("-") and a not in ("--check", "--fill")]
    if unknown:
        # an option this script does not know must not start every measurement (minutes of runs)
        raise SystemExit(f"unknown option {unknown[0]!r}: --check, --fill, -h/--help, or group names")
    if "--check" in argv:
        problems = check(load_store())
        print("\n".join(problems) or "every span is a measured number")
        return 1 if problems else 0
    store = load_store()
    if "--fill" not in argv:
        groups = [a for a in argv if not a.startswith("--")] or list(GROUPS)
        for g in groups:
            if g not in GROUPS:
                raise SystemExit(f"unknown group {g!r}; groups: {', '.join(GROUPS)}")
        for g in groups:
            fn, names = GROUPS[g]
            t = time.perf_counter()
            values = fn()
            if set(values) != set(names):
                raise SystemExit(f"group {g}: made {sorted(values)}, declares {sorted(names)}")
            stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
            store = load_store()  # as it is now: another group may have been measured meanwhile
            for k, v in values.items():
                store[k] = {
                    "value": v,
                    "group": g,
                    "measured": stamp,
                    "cpus": os.cpu_count(),
                    "load_1min": round(os.getloadavg()[0], 1),  # a shared machine's timings read with it
                }
            STORE.write_text(json.dumps(store, indent=1, sort_keys=True, ensure_ascii=False) + "\n")
            print(f"{g}: {len(values)} numbers in {time.perf_counter() - t:.1f} s")
    values = {k: v["value"] for k, v in store.items()}
    for path in doc_files():
        text = path.read_text(encoding="utf-8")
        new = fill(text, values)
        if new != text:
            path.write_text(new, encoding="utf-8")
            print(f"filled {path.relative_to(ROOT)}")
    problems = check(store)
    print("\n".join(problems))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
