"""The recommendation's sentences read right: "required" only when the study sets min_yield;
"highest yield" only among the designs it names, with how many were compared; a difference
within the sampling error said as a tie; numbers rounded to 2-3 significant figures with units."""

from __future__ import annotations

import math
import re

import pandas as pd

from explorer.analysis.robust.recommendation import recommend


def _row(**kw) -> dict:
    base = {
        "rank": 1,
        "bender": "CMBR08",
        "A_r0_mm2": 0.145,
        "d_mm": 0.75,
        "x0_mm": 0.04904,
        "x_max_mm": 0.2,
        "qvr_max_lpm": 1.2,
        "stroke_margin_um": 10.0,
        "force_margin_N": 2.0,
        "q_null_lpm": 0.01,
        "stroke_margin_p05_um": 3.0,
        "force_margin_p05_N": 1.0,
        "yield": 0.546,
        "yield_se": 0.016,
    }
    base.update(kw)
    return base


def _two(y1=0.546, y2=0.547, se=0.016):
    # the case: the runner-up beats the recommended one by one sample in 1024
    return pd.DataFrame(
        [
            _row(**{"yield": y1, "yield_se": se}),
            _row(
                rank=2,
                A_r0_mm2=0.15,
                qvr_max_lpm=1.22307,
                stroke_margin_p05_um=2.371,
                **{"yield": y2, "yield_se": se},
            ),
        ]
    )


def test_required_only_when_the_study_sets_min_yield():
    free = recommend(_two(), min_yield=0.99, met=False, required=False, n_samples=1024)
    assert "required" not in free["text"] and "target" in free["text"] and "sets no min_yield" in free["text"]
    assert free["yield_required"] is False
    given = recommend(_two(), min_yield=0.99, met=False, required=True, n_samples=1024)
    assert "required 99.0%" in given["text"] and "target" not in given["text"]
    assert given["yield_required"] is True


def test_highest_yield_is_said_among_the_designs_compared_with_their_number():
    # four candidates, none confirmed: "among the 4 distinct candidates compared"
    rows = pd.DataFrame(
        [_row(rank=i + 1, A_r0_mm2=0.1 + 0.05 * i, **{"yield": 0.3 + 0.1 * i}) for i in range(4)]
    )
    rec = recommend(rows, min_yield=0.99, met=False, required=True)
    assert abs(rec["design"]["yield"] - 0.6) < 1e-12 and rec["compared"] == 4
    assert "highest yield among the 4 distinct candidates compared" in rec["warning"]
    # confirmed, two pass: only those two were compared
    rows["confirmed_status"] = ["pass", "fail", "pass", "fail"]
    rows["n_requirements"], rows["n_met"] = 10, [10, 9, 10, 9]
    rec = recommend(rows, min_yield=0.99, met=True, required=True)
    assert rec["design"]["rank"] == 3 and rec["compared"] == 2
    assert "among the 2 distinct candidates that pass the full model" in rec["warning"]
    assert "No design of this study" not in rec["warning"]  # a design of the ranking meets it


def test_a_yield_difference_within_the_sampling_error_is_a_tie():
    tie = recommend(_two(0.546, 0.547), min_yield=0.99, met=False, n_samples=1024)
    se = math.hypot(0.016, 0.016)  # the error of a difference of two yields
    assert abs(0.547 - 0.546) < se
    assert "are a tie" in tie["text"] and "the same yield within the sampling error" in tie["text"]
    apart = recommend(_two(0.40, 0.60), min_yield=0.99, met=False, n_samples=1024)
    assert 0.2 > se and "tie" not in apart["text"] and "same yield" not in apart["text"]


def test_numbers_are_rounded_and_the_trade_reads_in_words():
    rec = recommend(_two(0.40, 0.60), min_yield=0.3, met=True, required=False, n_samples=1024)
    runner = next(s for s in rec["sentences"] if s.startswith("The runner-up"))
    # 1.22307 - 1.2 = 0.02307 L/min more; 2.371 - 3.0 = -0.629 µm; +20 points of yield
    assert "0.0231 L/min more pilot flow" in runner
    assert "0.629 µm less 5th-percentile stroke margin" in runner
    assert "20.0 points more yield" in runner and "(60.0%)" in runner
    assert not re.search(r"[−+]\d", runner)  # no signed numbers
    # no number of more than 3 significant figures outside the design's coordinates (A_r0, d, x0)
    for s in rec["sentences"]:
        body = re.sub(r"A_r0 = [\d.]+ mm², d = [\d.]+ mm, x0 = [\d.]+ µm", "", s)
        for num in re.findall(r"\d+\.\d+|\d{4,}", body):
            if num == "1024":  # the number of samples
                continue
            assert len(num.replace(".", "").lstrip("0")) <= 3, (num, s)


def test_build_only_for_a_design_that_passes_the_full_model_and_meets_the_yield():
    """The first sentence is the instruction a designer reads: "Build" for a design the full model
    passed with its yield at the target; never for one that fails full-model checks."""

    def first(rows, min_yield):
        return recommend(pd.DataFrame(rows), min_yield=min_yield, met=False, required=True, n_samples=1024)[
            "sentences"
        ][0]

    passing = _row(confirmed_status="pass", n_requirements=28, n_met=28, **{"yield": 0.95})
    assert first([passing], 0.9).startswith("Build CMBR08")
    short = first([passing], 0.99)
    assert short.startswith("Best design: CMBR08") and "yield is short" in short and "Build" not in short
    failing = _row(confirmed_status="fail", n_requirements=28, n_met=24, **{"yield": 0.95})
    miss = first([failing], 0.9)
    assert miss.startswith("No confirmed design passes the full model. Nearest: CMBR08")
    assert "fails 4 full-model checks at nominal" in miss and "not a design to build" in miss
    band = "a at the band's worst case: 1; b at the band's worst case: 2"
    banded = first([{**failing, "robust_failed": band}], 0.9)
    assert "fails 4 full-model checks at nominal, 2 at the worst case of the unknowns' band" in banded
    assert first([_row()], 0.5).startswith("Best on the simplified model: CMBR08")
