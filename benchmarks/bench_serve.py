"""Load on ``explorer serve``'s endpoint: 50 concurrent ``GET /api/evaluate`` requests (50
different designs), each answer checked against ``explorer.evaluate`` in this process; the
95th-percentile latency is printed, and its ratio to the same number of requests sent one at a
time (the baseline, measured in this run). Traffic goes only to the server this script starts
on 127.0.0.1, and the script is bounded in count (ROUNDS × 50 requests) and time (TIME_LIMIT_S).

Machines here are shared and noisy: compare the ratio, not the absolute numbers.
Usage: python benchmarks/bench_serve.py [rounds]
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "studies" / "paper.toml"
N = 50
ROUNDS = int(sys.argv[1]) if len(sys.argv) > 1 else 3
TIME_LIMIT_S = 120.0
BENDERS = ("CMBR02", "CMBR03", "CMBR04", "CMBR05", "CMBR07", "CMBR08")


def designs():
    out = []
    for i in range(N):
        out.append(
            {
                "A_r0": f"{0.05 + 0.007 * i:.4f} mm^2",
                "d": f"{0.5 + 0.02 * i:.3f} mm",
                "bender": BENDERS[i % 6],
            }
        )
    return out


def start_server(workspace: Path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    log = workspace / "serve.log"
    f = open(log, "w")  # noqa: SIM115
    cmd = [
        sys.executable,
        "-m",
        "explorer.cli",
        "serve",
        str(PAPER),
        "--port",
        "0",
        "--workspace",
        str(workspace / "ws"),
    ]
    # SIGINT at its default in the server (a benchmark started in the background ignores SIGINT,
    # the server would inherit that, ignore the Ctrl-C that stops it and be killed after a wait)
    proc = subprocess.Popen(
        cmd,
        stdout=f,
        stderr=subprocess.STDOUT,
        env=env,
        cwd=ROOT,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    end = time.monotonic() + 60
    while time.monotonic() < end:
        m = re.search(r"on (http://127\.0\.0\.1:\d+/)", log.read_text())
        if m:
            return proc, f, m.group(1)
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    proc.kill()
    raise SystemExit(f"explorer serve did not start:\n{log.read_text()}")


def get(url: str, design: dict) -> tuple[float, dict]:
    q = urllib.parse.urlencode(design)
    t0 = time.perf_counter()
    with urllib.request.urlopen(f"{url}api/evaluate?{q}", timeout=30) as r:
        body = json.loads(r.read())
        assert r.status == 200, body
    return time.perf_counter() - t0, body


def same(a: dict, b: dict) -> bool:
    for k, v in a.items():
        w = b.get(k)
        if isinstance(v, float) and isinstance(w, float):
            if not (math.isclose(v, w, rel_tol=1e-12, abs_tol=1e-15) or (math.isnan(v) and math.isnan(w))):
                return False
        elif v != w:
            return False
    return set(a) == set(b)


def p95(xs):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, math.ceil(0.95 * len(xs)) - 1)]


def main() -> int:
    sys.path.insert(0, str(ROOT))
    import explorer

    study = explorer.load_study(PAPER)
    ds = designs()
    want = [json.loads(json.dumps(explorer.evaluate(study, **d), allow_nan=True)) for d in ds]
    t_start = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        proc, f, url = start_server(Path(tmp))
        try:
            get(url, ds[0])  # the first request warms the server
            seq, conc, wrong = [], [], 0
            for _ in range(ROUNDS):
                if time.monotonic() - t_start > TIME_LIMIT_S:
                    break
                for d, w in zip(ds, want):  # baseline: one at a time
                    t, body = get(url, d)
                    seq.append(t)
                    wrong += not same(body, w)
                results: list = [None] * N
                barrier = threading.Barrier(N)

                def one(i):
                    barrier.wait()
                    results[i] = get(url, ds[i])

                threads = [threading.Thread(target=one, args=(i,)) for i in range(N)]
                for t in threads:
                    t.start()
                for t in threads:
                    t.join(60)
                for (t, body), w in zip(results, want):
                    conc.append(t)
                    wrong += not same(body, w)
            print(
                f"{len(conc)} concurrent requests ({N} at once) and {len(seq)} sequential, {wrong} wrong answers"
            )
            print(f"sequential: median {statistics.median(seq) * 1e3:.1f} ms, p95 {p95(seq) * 1e3:.1f} ms")
            print(f"concurrent: median {statistics.median(conc) * 1e3:.1f} ms, p95 {p95(conc) * 1e3:.1f} ms")
            print(f"p95 ratio concurrent / sequential: {p95(conc) / p95(seq):.1f}")
            return 1 if wrong else 0
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
            f.close()


if __name__ == "__main__":
    raise SystemExit(main())
