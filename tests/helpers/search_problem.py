"""A synthetic design problem for the search's tests: a pool of designs whose 'full model' is
a known closed-form function, with a pass region the first round (picked by yield) misses."""

from __future__ import annotations

import numpy as np
import pandas as pd

from explorer.analysis.search import Outcome
from explorer.inputs.study.requirements import Requirement

SETTLING = Requirement("settling_time_ms", "0.3mm", max=15.0)
RIPPLE = Requirement("hold_ripple_um", "0.7mm", max=20.0)
REQUIREMENTS = (SETTLING, RIPPLE)
COST = 100  # simulations per design


def pool(n: int = 25) -> pd.DataFrame:
    """Two benders on an n x n (A_r0, d) grid, ranked by yield (high yield at small A_r0)."""
    A, d = np.meshgrid(np.linspace(0.05, 0.4, n), np.linspace(0.4, 1.6, n), indexing="ij")
    rows = []
    for b in ("B1", "B2"):
        for a, dd in zip(A.ravel(), d.ravel()):
            rows.append(
                {
                    "bender": b,
                    "A_r0_mm2": float(a),
                    "d_mm": float(dd),
                    "x0_mm": 0.01,
                    "x_max_mm": float(a / dd),
                    "qvr_max_lpm": float(5 * a),
                    "stroke_margin_um": float(100 - 200 * a),
                    "stroke_margin_p05_um": float(90 - 200 * a),
                    "yield": float(0.99 - 1.2 * (a - 0.05) - (0.02 if b == "B2" else 0.0)),
                }
            )
    t = pd.DataFrame(rows).sort_values("yield", ascending=False, kind="stable").reset_index(drop=True)
    t.insert(0, "rank", np.arange(1, len(t) + 1))
    return t


def settling(a, d, bender) -> float:
    """[ms]: below 15 only in an ellipse around A_r0 0.33 mm², d 1.3 mm, bender B2."""
    return 10.0 + 8.0 * ((a - 0.33) ** 2 / 0.004 + (d - 1.3) ** 2 / 0.08) + (6.0 if bender == "B1" else 0.0)


def ripple(a, d, bender) -> float:
    """[um], peak to peak: below 20 for d above about 0.9 mm."""
    return 8.0 + 40.0 * max(0.0, 1.2 - d) ** 2 * 10.0


def values(row) -> dict:
    a, d, b = float(row["A_r0_mm2"]), float(row["d_mm"]), row["bender"]
    return {SETTLING.name: settling(a, d, b), RIPPLE.name: ripple(a, d, b)}


def outcome(row) -> Outcome:
    v = values(row)
    obs = {
        SETTLING.name: {"nominal": v[SETTLING.name] - 1.0, "worst repeat": v[SETTLING.name]},
        RIPPLE.name: {"nominal": v[RIPPLE.name]},
    }
    return Outcome(int(row["rank"]), obs, COST, True)


def evaluate(rows: pd.DataFrame) -> list[Outcome]:
    return [outcome(r) for _, r in rows.iterrows()]


def evaluate_reversed(rows: pd.DataFrame) -> list[Outcome]:
    """The same outcomes, completed in another order."""
    return list(reversed(evaluate(rows)))


def passes(row, requirements=REQUIREMENTS) -> bool:
    """Independent check of the synthetic truth against (possibly relaxed) requirements."""
    v = values(row)
    return all(r.check(v[r.name]) for r in requirements)


ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]
