"""End-to-end wall time of the paper study (sweep, rank, optimise, confirm top 5 x 6 full-model
tests, report), serial against ``--jobs 2``, in one run; the same on a confirmation-heavy
variant (top 40 x 6 = 240 simulations, no optimiser) where the simulations dominate; and the
cost of the cyclic step tests (``step_repeats = 3``, the default) against one repeat.

Each measurement is a fresh ``explorer run`` process with a fresh output directory (a cold
simulation cache: nothing of the study computed before). The first one also starts from an
empty numba cache: the first run after an install, which compiles the kernels (the full
model's integrator alone about 5 s of one core); the serial/parallel pairs then share a warm
numba cache, as every later run on the machine does. "Cold" below is that: a fresh output
directory with the compiled code cached (issue 10's target, <= 20 s); the first run after an
install is printed beside it. The stage timings ``explorer run`` prints are shown beside the
totals. Usage: python benchmarks/bench_pipeline.py
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
STUDY = ROOT / "studies" / "paper.toml"


def run(study: Path, out: Path, env: dict, *args) -> tuple[float, str]:
    cmd = [sys.executable, "-m", "explorer.cli", "run", str(study), "--out", str(out), *args]
    t = time.perf_counter()
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if r.returncode not in (0, 5, 6):  # 5, 6: completed, and no design meets (docs/running.md)
        sys.exit(f"explorer run failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    m = re.search(r"^timings: (.*)$", r.stdout, re.M)
    return wall, m.group(1) if m else ""


def main():
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp / "numba")}
        heavy = tmp / "heavy.toml"
        text = STUDY.read_text()
        text = text[: text.index("[optimise]")] if "[optimise]" in text else text
        heavy.write_text(text.replace("top_k = 5", "top_k = 40"))
        # the cost of the cyclic step tests (issue 10): the same study with one repeat of each step
        once = tmp / "once.toml"
        once.write_text(STUDY.read_text().replace("[tests]\n", "[tests]\nstep_repeats = 1\n", 1))
        rows = [
            (
                "paper study, first run after install (empty numba cache), --jobs 2",
                *run(STUDY, tmp / "cold", env, "--jobs", "2"),
            )
        ]
        s = run(STUDY, tmp / "serial", env, "--backend", "serial")
        p = run(STUDY, tmp / "jobs2", env, "--jobs", "2")
        c = run(STUDY, tmp / "jobs2", env, "--jobs", "2")
        hs = run(heavy, tmp / "hserial", env, "--backend", "serial")
        hp = run(heavy, tmp / "hjobs2", env, "--jobs", "2")
        r1 = run(once, tmp / "once", env, "--jobs", "2")
        # the 6 mm / 350 bar valve's study, cold (the everyday target: 30 s on 2 cores)
        shp = run(ROOT / "studies" / "small_high_pressure.toml", tmp / "shp", env, "--jobs", "2")
    rows += [
        ("paper study, serial", *s),
        ("paper study, cold (fresh output directory), --jobs 2", *p),
        ("paper study, rerun from the cache", *c),
        ("top 40 x 6 tests, serial", *hs),
        ("top 40 x 6 tests, --jobs 2", *hp),
        ("paper study, step_repeats = 1 (default 3), --jobs 2", *r1),
        ("small_high_pressure study (6 mm, 350 bar), cold, --jobs 2", *shp),
    ]
    for name, wall, timings in rows:
        print(f"{name:<55}{wall:7.2f} s   [{timings}]")
    print(
        f"cold end to end (fresh output directory, compiled code cached): {p[0]:.2f} s (target <= 15 s); "
        f"first run after an install, compiling the kernels: {rows[0][1]:.2f} s"
    )
    print(f"speed-up serial / --jobs 2, paper study end to end: {s[0] / p[0]:.2f}x (target >= 1.7x)")
    print(f"speed-up serial / --jobs 2, top 40 x 6 tests end to end: {hs[0] / hp[0]:.2f}x")
    # issue 15: the optimiser's result and the report are read back by content hash (pipeline/memo.py)
    print(
        f"rerun with nothing changed: {c[0]:.2f} s = {c[0] / p[0]:.2f}x the cold-cache run ({p[0]:.2f} s), "
        f"target <= 2 s; stages: {c[1]}"
    )
    print(f"the 6 mm / 350 bar valve's study, cold: {shp[0]:.2f} s (target <= 30 s)")
    sims = [
        float(m.group(1)) if (m := re.search(r"simulations ([0-9.]+) s", t)) else float("nan")
        for t in (p[1], r1[1])
    ]
    print(
        f"cost of step_repeats = 3 against 1, paper study --jobs 2: end to end {p[0]:.2f} s vs {r1[0]:.2f} s, "
        f"simulations stage {sims[0]:.2f} s vs {sims[1]:.2f} s"
    )


if __name__ == "__main__":
    main()
