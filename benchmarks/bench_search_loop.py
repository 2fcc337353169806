"""The closed-loop search on a synthetic problem: rounds and simulations to ``top_k`` passing
designs, against confirming designs in the simplified model's order (yield first: today's
one-shot confirmation extended until ``top_k`` pass), and the surrogate's fit time.

The problem: a pool the size of the paper study's ranked table (6 benders x 100 A_r0 x 84 d =
50400 designs, ranked by a yield that falls with A_r0) and a 'full model' in closed form whose
pass region (a settling time under 15 ms in an ellipse around A_r0 0.33 mm², d 1.3 mm, for
the benders of smaller catalog stroke; a ripple bound) holds 2 % of the pool, far down the
yield order (the 32234th design is the fifth to pass).
Each design costs 400 simulations (the paper study's auto-tuned design: a tuning of <= 300,
6 tests, 16 band samples of the 6 tests).

Printed: for the Gaussian-process and the trees surrogates, the rounds, designs and
simulations to 5 passing designs and the ratio of simulations against the yield order; the
median and largest fit-and-rank time of a round, and that time against the round's
simulations at 20 ms each on 2 cores. Machines here are shared and noisy: read the ratios.

Usage: python benchmarks/bench_search_loop.py
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import pandas as pd

from explorer.analysis.search import Outcome, run_search
from explorer.inputs.study.requirements import Requirement

SETTLING = Requirement("settling_time_ms", "0.3mm", max=15.0)
RIPPLE = Requirement("hold_ripple_um", "0.7mm", max=20.0)
REQS = (SETTLING, RIPPLE)
COST = 400
TOP_K = 5
BENDERS = {"CMBR02": 1.0, "CMBR03": 0.8, "CMBR04": 0.0, "CMBR05": 0.2, "CMBR07": 0.5, "CMBR08": 0.9}


def pool() -> pd.DataFrame:
    A, d = np.meshgrid(np.linspace(0.05, 0.4, 100), np.linspace(0.4, 1.6, 84), indexing="ij")
    parts = []
    for b, offset in BENDERS.items():
        parts.append(
            pd.DataFrame(
                {
                    "bender": b,
                    "A_r0_mm2": A.ravel(),
                    "d_mm": d.ravel(),
                    "x0_mm": 0.01,
                    "x_max_mm": A.ravel() / d.ravel(),
                    "qvr_max_lpm": 5 * A.ravel(),
                    "stroke_margin_um": 100 - 200 * A.ravel() - 30 * offset,
                    "L_max_um": 40 + 20 * offset,
                    "yield": 0.99 - 1.2 * (A.ravel() - 0.05) - 0.02 * offset,
                    "_offset": offset,
                }
            )
        )
    t = pd.concat(parts, ignore_index=True).sort_values("yield", ascending=False, kind="stable")
    t = t.reset_index(drop=True)
    t.insert(0, "rank", np.arange(1, len(t) + 1))
    return t


def truth(row) -> dict:
    a, d, off = float(row["A_r0_mm2"]), float(row["d_mm"]), float(row["_offset"])
    settle = 10.0 + 8.0 * ((a - 0.33) ** 2 / 0.004 + (d - 1.3) ** 2 / 0.08) + 12.0 * off
    ripple = 8.0 + 400.0 * max(0.0, 1.2 - d) ** 2
    return {SETTLING.name: settle, RIPPLE.name: ripple}


def evaluate(rows):
    out = []
    for _, r in rows.iterrows():
        v = truth(r)
        obs = {SETTLING.name: {"nominal": v[SETTLING.name] - 1, "worst repeat": v[SETTLING.name]}}
        obs[RIPPLE.name] = {"nominal": v[RIPPLE.name]}
        out.append(Outcome(int(r["rank"]), obs, COST, True))
    return out


def yield_order(p) -> int:
    """Designs confirmed in the pool's order until TOP_K pass."""
    n = passed = 0
    for _, r in p.iterrows():
        n += 1
        v = truth(r)
        passed += v[SETTLING.name] <= 15.0 and v[RIPPLE.name] <= 20.0
        if passed >= TOP_K:
            break
    return n


def main():
    p = pool()
    n_pass = sum(truth(r)[SETTLING.name] <= 15 and truth(r)[RIPPLE.name] <= 20 for _, r in p.iterrows())
    base = yield_order(p)
    print(f"pool: {len(p)} designs, {n_pass} pass ({n_pass / len(p):.2%})")
    print(f"yield order: {base} designs = {base * COST} simulations to {TOP_K} passing")
    run_search(p.head(200), evaluate, REQS, top_k=1, budget=2 * COST, round_size=2)  # imports, warm-up
    for kind in ("gp", "trees"):
        t = time.perf_counter()
        res = run_search(
            p, evaluate, REQS, top_k=TOP_K, budget=100_000, round_size=6, surrogate=kind, cost_estimate=COST
        )
        wall = time.perf_counter() - t
        fit = res.fit_s or [0.0]
        sims_s = 6 * COST * 0.020 / 2  # one round's simulations at 20 ms each on 2 cores
        print(
            f"{kind}: {res.stop}; {res.n_rounds} rounds, {len(res.outcomes)} designs, {res.simulations} "
            f"simulations ({len(res.passing)} passing): {base * COST / max(res.simulations, 1):.1f}x fewer than "
            f"the yield order; fit and rank per round median {statistics.median(fit):.2f} s, max {max(fit):.2f} s "
            f"(= {statistics.median(fit) / sims_s:.1%} of a round's {sims_s:.0f} s of simulations); "
            f"wall {wall:.1f} s"
        )


if __name__ == "__main__":
    main()
