"""Named designs side by side (``explorer compare``, :func:`explorer.compare`): the simplified
model's quantities and margins of each, and with ``simulate`` the full model's metrics of the
study's ``[tests]`` (the columns of ``confirmed.csv``: ``rise_time_ms_at_1mm``, ...).

The designs are those given (design strings, dicts, a table: :mod:`explorer.analysis.designs.table`), or the
study's ``[[reference_designs]]`` when none is given.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from explorer.analysis.designs.table import evaluate_designs
from explorer.core.columns import DESIGN_CORE_COLUMNS
from explorer.core.errors import StudyError
from explorer.core.units import DISPLAY_FACTOR as F
from explorer.inputs.study.tests import resolve_tests
from explorer.physics.transient import system_from_study
from explorer.pipeline.tasks import bench_tests, simulate_task

__all__ = ["compare", "COMPARE_ROWS"]

#: the simplified-model quantities shown by ``explorer compare`` (those present), in order
COMPARE_ROWS = [
    *DESIGN_CORE_COLUMNS,
    "p_l_bar",
    "p_r_bar",
    "F_flow0_N",
    "x0_failsafe_mm",
    "g_operating_point",
    "g_stroke",
    "g_force",
    "g_meter",
    "g_fail_safe",
    "feasible",
    "violated",
]


def compare(study, designs=None, *, simulate: bool = False) -> pd.DataFrame:
    """One row per design (``name`` first): the simplified model's outputs and margins, and with
    ``simulate`` the full-model metrics of every test of the study's ``[tests]``
    (``<metric>_at_<test>``, ``success``, ``failures``).

    Parameters
    ----------
    study : explorer.inputs.study.Study
    designs : design strings (``"paper: A_r0=0.1 mm^2, d=1 mm, bender=CMBR08"``), dicts, Designs
        or a table (:func:`explorer.analysis.designs.table.evaluate_designs`); default the study's
        ``[[reference_designs]]``
    simulate : also run the full model on each design (a design with no operating point gets
        ``success = False`` and why)

    Raises
    ------
    StudyError
        No design given and the study has no ``[[reference_designs]]``, or a design is malformed.
    """
    if designs is None or (not isinstance(designs, pd.DataFrame) and len(designs) == 0):
        designs = list(getattr(study, "reference_designs", None) or ())
        if not designs:
            raise StudyError(
                f'{study.source}: no design to compare; give --design "name: A_r0=..., d=..., '
                'bender=..." or write [[reference_designs]] in the study'
            )
    table = evaluate_designs(study, designs)
    if "name" not in table.columns:
        table.insert(0, "name", [f"design {i + 1}" for i in range(len(table))])
    if len(set(table["name"])) < len(table):  # names label the columns of the output
        seen: dict = {}
        names = []
        for n in table["name"]:
            seen[n] = seen.get(n, 0) + 1
            names.append(n if seen[n] == 1 else f"{n} ({seen[n]})")
        table["name"] = names
    if simulate:
        table = _with_metrics(study, table)
    return table


def _with_metrics(study, table: pd.DataFrame) -> pd.DataFrame:
    """The full model's metrics of each design's tests, as columns ``<metric>_at_<test>``."""
    tests = bench_tests(resolve_tests(study))
    rows = []
    for _, row in table.iterrows():
        out: dict = {}
        failures = []
        if not np.isfinite(row["x_max_mm"]):
            failures.append("no operating point (p_r <= p_T): nothing to simulate")
        else:
            system = system_from_study(
                study,
                A_r0=row["A_r0_mm2"] / F["mm2"],
                d=row["d_mm"] / F["mm"],
                bender=study.catalog[row["bender"]],
                x0=row["x0_mm"] / F["mm"],
                x_max=row["x_max_mm"] / F["mm"],
            )
            for label, test in tests:
                rec = simulate_task(system, test)
                for name, value in rec["metrics"].items():
                    out[f"{name}_at_{label}"] = value
                if not rec["success"]:
                    failures.append(f"{label}: {rec['message']}")
        out["success"] = not failures
        out["failures"] = "; ".join(failures)
        rows.append(out)
    return pd.concat([table, pd.DataFrame(rows, index=table.index)], axis=1)
