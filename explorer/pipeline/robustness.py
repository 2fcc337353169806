"""The robust part of a run: the yield of every ranked design under the study's
``[tolerances]``, the distinct designs the full model confirms, the ``[[reference_designs]]``
beside them, and ``recommendation.json``: one design to build and why.

:func:`robust_stage` runs after the sweep and before the simulations; the pipeline builds its
tasks from :attr:`RobustStage.task_rows` (the distinct candidates, best first) and
:meth:`RobustStage.reference_tasks`, and after the confirmation :meth:`RobustStage.write`
writes the recommendation. Reference designs carry negative ranks (-1, -2, ...) in the
confirmation table, with ``source = "reference"`` and their ``name``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from explorer.analysis.designs.drive_remnant import loop_remnant_voltage
from explorer.analysis.designs.point import resolve_x0
from explorer.analysis.robust.recommendation import recommend
from explorer.analysis.robust.selection import remnant_band, robust_selection, robust_table
from explorer.analysis.robust.tolerances import draw_samples, study_tolerances
from explorer.analysis.survey.ranking import design_table
from explorer.core.io import dumps, write_text_atomic
from explorer.core.units import DISPLAY_FACTOR
from explorer.inputs.study.unknowns import study_unknowns
from explorer.pipeline.tasks import build_tasks

__all__ = ["RobustStage", "robust_stage", "reference_rows", "REFERENCE_SOURCE"]

REFERENCE_SOURCE = "reference"


def reference_rows(study):
    """Design-table rows of the study's ``[[reference_designs]]`` (x0 from each one's rule), with
    ``name`` and negative ``rank``; None when there are none."""
    refs = study.reference_designs
    if not refs:
        return None
    stage = study.stage()
    bs, x0 = [], []
    for r in refs:
        b = study.catalog[r.bender]
        bs.append(b)
        x0.append(resolve_x0(study, r.d, b, r.x0, A_r0=r.A_r0))
    t = design_table(stage, [r.A_r0 for r in refs], [r.d for r in refs], bs, x0, fail_safe=study.fail_safe)
    t.insert(0, "pareto_rank", np.nan)
    t.insert(0, "rank", -np.arange(1, len(refs) + 1))
    t.insert(0, "name", [r.name for r in refs])
    return t


@dataclass
class RobustStage:
    """What :func:`robust_stage` computed, and what the pipeline asks of it."""

    study: Any
    result: Any  # explorer.analysis.robust.selection.RobustResult
    references: Any  # reference rows (design table + yields), or None
    timings: dict = field(default_factory=dict)
    recommendation: dict | None = None

    @property
    def task_rows(self):
        """The distinct candidates, in the order chosen (design-table columns, sweep ranks)."""
        return self.result.candidates

    def reference_tasks(self, study, tests) -> list:
        """Full-model tasks of the reference designs that have an operating point (x_max)."""
        refs = self.references
        if refs is None or not len(refs):
            return []
        ok = refs[np.isfinite(refs["x_max_mm"].to_numpy(dtype=float))]
        return build_tasks(study, ok, tests, len(ok)) if len(ok) else []

    def lookup(self, ranked):
        """``ranked`` with the reference rows appended (the confirmation looks designs up by rank)."""
        if self.references is None or not len(self.references):
            return ranked
        return pd.concat([ranked, self.references.drop(columns=["name"])], ignore_index=True)

    def label(self, confirmed, requirements=()):
        """The confirmation table with the reference rows named (``source``, ``name``), the
        recommendation made from it (:meth:`recommend`) and its row first, ``recommended`` True."""
        self.recommend(confirmed, requirements)
        if confirmed is None or not len(confirmed):
            return confirmed
        out = confirmed.copy()
        if self.references is not None:
            names = dict(zip(self.references["rank"], self.references["name"]))
            ref = out["rank"].isin(list(names))
            out.loc[ref, "source"] = REFERENCE_SOURCE
            out.insert(out.columns.get_loc("source") + 1, "name", out["rank"].map(names).fillna(""))
        best = (self.recommendation or {}).get("design") or {}
        rec = (out["rank"] == best.get("rank")) & (out["source"] == "sweep")
        out.insert(1, "recommended", rec.to_numpy())
        return pd.concat([out[rec], out[~rec]], ignore_index=True)

    def drive_yields(self, confirmed):
        """``confirmed`` with ``yield`` and ``yield_drive`` after ``q_null_drive_lpm``: each
        design's yield through the samples of the ranking, its null leakage checked with the
        bound remnant the ranking uses (``yield``, as in ``ranked.csv``) and with the remnant its
        own tests leave plus its controller's standing offset at null (``yield_drive``:
        ``remnant_drive_V`` + ``V_offset_null_V`` of
        :func:`explorer.analysis.designs.drive_remnant.drive_columns`; NaN without a measured
        drive), or, where the drive test's history gave it, the steady bender voltage that leaks
        as the loop's own state at null (``V_null_loop_V``, through
        :func:`~explorer.analysis.designs.drive_remnant.loop_remnant_voltage`), held the same in
        every sample. The two agree when the null leakage is not checked."""
        if confirmed is None or not len(confirmed) or "remnant_drive_V" not in confirmed.columns:
            return confirmed
        study, tol = self.study, self.result.tolerances
        stage, benders = study.stage(), list(study.catalog)
        samples = draw_samples(tol, stage, benders)
        out = confirmed.copy()
        ys = {"yield": np.full(len(out), np.nan), "yield_drive": np.full(len(out), np.nan)}
        for i, rem in enumerate(out["remnant_drive_V"].to_numpy(dtype=float)):
            if out["bender"].iloc[i] not in study.catalog.names:
                continue
            row = out.iloc[[i]][["bender", "A_r0_mm2", "d_mm", "x0_mm"]]
            if "V_offset_null_V" in out.columns:
                rem = rem + float(out["V_offset_null_V"].iloc[i])
            loop = float(out["V_null_loop_V"].iloc[i]) if "V_null_loop_V" in out.columns else math.nan
            if math.isfinite(loop):  # the loop's own state at null, where its history is at hand
                rem = loop_remnant_voltage(stage, study.catalog[out["bender"].iloc[i]], loop)
            for key, st in (
                ("yield", stage),
                ("yield_drive", dataclasses.replace(stage, remnant_voltage=rem)),
            ):
                if math.isfinite(st.remnant_voltage):
                    rt = robust_table(st, benders, row, tol, fail_safe=study.fail_safe, samples=samples)
                    ys[key][i] = float(rt["yield"].iloc[0])
        out = out.drop(columns=[k for k in ys if k in out.columns])
        last = "x_null_loop_um" if "x_null_loop_um" in out.columns else "q_null_drive_lpm"
        at = out.columns.get_loc(last) + 1
        for j, key in enumerate(ys):
            out.insert(at + j, key, ys[key])
        return out

    def recommend(self, confirmed, requirements=()) -> dict:
        """The recommendation from the candidates, with the full model's verdicts when there are any."""
        cand = _merge(self.result.candidates, confirmed)
        refs = _merge(self.references, confirmed) if self.references is not None else None
        rr = self.result.ranking
        self.recommendation = recommend(
            cand,
            min_yield=rr.min_yield,
            met=rr.met,
            tol=self.result.tolerances,
            requirements=requirements,
            references=refs,
            summary=rr.summary(),
            required=self.study.ranking.min_yield is not None,  # "required" only when the study sets it
        )
        return self.recommendation

    def write(self, out_dir, confirmed, requirements) -> dict:
        """Write ``recommendation.json`` (the recommendation of :meth:`label`, made here when
        nothing was confirmed); returns the files written."""
        if self.recommendation is None:
            self.recommend(confirmed, requirements)
        cand = _merge(self.result.candidates, confirmed)
        self.recommendation["candidates"] = [_json_row(r) for _, r in cand.iterrows()]
        self.recommendation["tolerances"] = _tolerance_records(self.result.tolerances)
        self.recommendation["min_separation"] = self.result.min_separation
        self.recommendation["pairwise_min_distance"] = self.result.pairwise_min_distance()
        path = Path(out_dir) / "recommendation.json"
        write_text_atomic(path, dumps(self.recommendation) + "\n")
        return {"recommendation": path}


def _merge(rows, confirmed):
    """``rows`` with the confirmation columns of the same rank (status, requirements, metrics)."""
    if rows is None or confirmed is None or not len(confirmed):
        return rows
    keep = [c for c in confirmed.columns if c not in rows.columns or c == "rank"]
    return rows.merge(confirmed[keep], on="rank", how="left")


def _json_row(row) -> dict:
    keys = [
        "rank",
        "name",
        "bender",
        "A_r0_mm2",
        "d_mm",
        "x0_mm",
        "qvr_max_lpm",
        "stroke_margin_um",
        "force_margin_N",
        "q_null_lpm",
        "q_null_drive_lpm",
        "q_null_loop_lpm",
        "yield",
        "yield_se",
        "yield_drive",
        "stroke_margin_p05_um",
        "force_margin_p05_N",
        "q_null_p95_lpm",
        "worst_tolerance",
        "robust_rank",
        "confirmed_status",
        "failed_requirements",
    ]
    out = {}
    for k in keys:
        if k in row:
            v = row[k]
            if isinstance(v, (np.integer,)):
                v = int(v)
            elif isinstance(v, (np.floating, float)):
                v = float(v) if math.isfinite(float(v)) else None
            out[k] = v
    return out


def _tolerance_records(tol) -> list:
    return [
        {"parameter": t.parameter, "kind": t.kind, "value": t.value, "text": t.text(), "source": t.source}
        for t in tol.items
        if t.value > 0
    ]


def robust_stage(study, study_result, requirements=None, k: int | None = None) -> RobustStage | None:
    """Yields of every ranked design (the ranked table of ``study_result`` gains the yield
    columns), the robust ranking, ``k`` (default top_k) distinct candidates and the references.
    None when ``[tolerances] enabled = false`` or nothing is feasible."""
    tol = study_tolerances(study, requirements)
    ranked = study_result.ranked
    if not tol.enabled or not len(ranked):
        return None
    t0 = time.perf_counter()
    k = study.ranking.top_k if k is None else k
    stage = study.stage()
    refs = reference_rows(study)
    # every catalog bender may appear in a reference; the ranked designs use the study's benders
    all_benders = list(study.catalog)
    res = robust_selection(
        stage,
        all_benders,
        ranked,
        tol,
        fail_safe=study.fail_safe,
        k=max(k, 1),
        min_yield=study.ranking.yield_target,
        min_separation=study.ranking.min_separation,
        references=refs,
        spans=_design_spans(study),
        remnant_max=remnant_band(study_unknowns(study))[1],
    )
    if k <= 0:
        res.candidates = res.candidates.iloc[:1]
    study_result.ranked = _with_yields(ranked, res)
    return RobustStage(study, res, res.references, {"robust_s": time.perf_counter() - t0})


def _design_spans(study):
    ds = study.design_space
    F = DISPLAY_FACTOR
    a, d = ds.A_r0.values(), ds.d.values()
    return [float(np.ptp(a)) * F["mm2"], float(np.ptp(d)) * F["mm"], 0.0]


def _with_yields(ranked, res):
    """The ranked table with the yield columns and the robust rank of every row."""
    table = res.table
    out = ranked.copy()
    for c in table.columns:
        if c not in out.columns:
            out[c] = table[c].to_numpy()
    rr = res.ranking.table[["rank", "robust_rank"]]
    out = out.merge(rr, on="rank", how="left")
    return out
