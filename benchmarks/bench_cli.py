"""Start-up of the command line: wall time of ``explorer evaluate … --json`` and ``explorer --help``
(and ``explorer catalog``) as ratios to ``python -c "import numpy"``, all measured in this run.

Each command runs as a fresh process (what a user waits for), ``REPEATS`` times interleaved with
the baseline; the median is reported. Machines here are shared and noisy: compare ratios, not
absolute numbers. Target (issue 9): evaluate <= 3x the numpy baseline.
Usage: python benchmarks/bench_cli.py [repeats]
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "studies" / "paper.toml"
REPEATS = int(sys.argv[1]) if len(sys.argv) > 1 else 9
TARGET = 3.0

COMMANDS = {
    "python -c 'import numpy'": [sys.executable, "-c", "import numpy"],
    "explorer evaluate --json": [
        sys.executable,
        "-m",
        "explorer.cli",
        "evaluate",
        str(PAPER),
        "--Ar0",
        "0.1",
        "--d",
        "1.0",
        "--bender",
        "CMBR08",
        "--json",
    ],
    "explorer --help": [sys.executable, "-m", "explorer.cli", "--help"],
    "explorer catalog": [sys.executable, "-m", "explorer.cli", "catalog"],
}


def wall(cmd) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    return time.perf_counter() - t0


def main() -> None:
    for cmd in COMMANDS.values():  # warm the file cache and numba's/Python's caches
        wall(cmd)
    times = {name: [] for name in COMMANDS}
    for _ in range(REPEATS):
        for name, cmd in COMMANDS.items():  # interleaved: load changes hit every command alike
            times[name].append(wall(cmd))
    med = {name: statistics.median(ts) for name, ts in times.items()}
    base = med["python -c 'import numpy'"]
    print(f"start-up, median of {REPEATS} fresh processes (ratio to python -c 'import numpy'):")
    for name, t in med.items():
        print(f"  {name:<28} {t * 1e3:7.0f} ms   {t / base:5.2f}x")
    ratio = med["explorer evaluate --json"] / base
    print(
        f"evaluate: {ratio:.2f}x the numpy baseline (target <= {TARGET:g}x): "
        + ("met" if ratio <= TARGET else "NOT met")
    )


if __name__ == "__main__":
    main()
