"""The optimiser's result and the report cached by content hash (explorer.pipeline.memo): a rerun
reads them back, a changed study recomputes them, a planted pickle is never loaded."""

from __future__ import annotations

import pickle

import pytest
from helpers.paths import ROOT

import explorer
from explorer.pipeline import memo

# ---- item 6: the optimiser's result and the report cached by content hash ------------------------


def _small_paper(study):
    """The paper's study on a coarse grid and a short optimiser front (the same code paths, fast)."""
    return study.replace(
        design_space={
            "A_r0": {"min": "0.05 mm^2", "max": "0.4 mm^2", "n": 15},
            "d": {"min": "0.4 mm", "max": "1.6 mm", "n": 13},
        },
        optimise={"points": 12},
    )


@pytest.mark.slow
def test_rerun_with_nothing_changed_reads_the_optimiser_and_the_report_back(tmp_path, monkeypatch):
    """A rerun computes neither the optimiser's result nor the report again (the report on disk is
    kept, byte for byte); a changed study recomputes both. (The time a rerun takes is measured in
    benchmarks/bench_pipeline.py.)"""
    import explorer.pipeline.run as run_mod
    import explorer.pipeline.stages as stages
    from explorer.inputs.study import load_study
    from explorer.pipeline import run_pipeline

    calls = {"optimise": 0, "report": 0}
    real_opt, real_rep = stages.optimise, run_mod.write_run_report

    def opt(*a, **k):
        calls["optimise"] += 1
        return real_opt(*a, **k)

    def rep(*a, **k):
        calls["report"] += 1
        return real_rep(*a, **k)

    monkeypatch.setattr(stages, "optimise", opt)  # the optimiser stage's
    monkeypatch.setattr(run_mod, "write_run_report", rep)
    study = _small_paper(load_study(ROOT / "studies" / "paper.toml"))
    first = run_pipeline(study, tmp_path, confirm_top=0)
    page = (tmp_path / "report.html").read_bytes()
    assert calls == {"optimise": 1, "report": 1}
    second = run_pipeline(study, tmp_path, confirm_top=0)
    assert calls == {"optimise": 1, "report": 1}  # nothing recomputed
    assert (tmp_path / "report.html").read_bytes() == page
    assert second.optimum.optimum == first.optimum.optimum
    assert second.optimum.pareto.equals(first.optimum.pareto)
    # a change the optimiser depends on (the main stage's spool diameter: its flow forces and
    # end areas) invalidates its memo: both again, and another optimum
    bigger = study.replace(main_stage={"spool_diameter": "9 mm"})
    third = run_pipeline(bigger, tmp_path, confirm_top=0)
    assert calls == {"optimise": 2, "report": 2}
    assert third.optimum.optimum != first.optimum.optimum
    # a change of what the run shows only (top_k: rows of the tables) rewrites the report; the
    # optimiser need not run again (test_optimiser_memo_ignores_top_k)
    run_pipeline(bigger.replace(ranking={"top_k": 3}), tmp_path, confirm_top=0)
    assert calls["report"] == 3


@pytest.mark.slow
def test_optimiser_memo_ignores_top_k(tmp_path, monkeypatch):
    """The optimiser does not read [ranking] top_k: a change of top_k alone reads its result back."""
    import explorer.pipeline.stages as stages
    from explorer.inputs.study import load_study
    from explorer.pipeline import run_pipeline

    calls = {"optimise": 0}
    real_opt = stages.optimise

    def opt(*a, **k):
        calls["optimise"] += 1
        return real_opt(*a, **k)

    monkeypatch.setattr(stages, "optimise", opt)
    study = _small_paper(load_study(ROOT / "studies" / "paper.toml"))
    run_pipeline(study, tmp_path, confirm_top=0)
    run_pipeline(study.replace(ranking={"top_k": 3}), tmp_path, confirm_top=0)
    assert calls["optimise"] == 1


def test_a_planted_optimiser_pickle_is_not_loaded(tmp_path, monkeypatch):
    """The optimiser's memo is a pickle in the run's output directory, which may come from
    anywhere: a file not signed with this user's key is never unpickled (it would run code)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    memo._signing_key.cache_clear()
    study = explorer.load_study(ROOT / "studies" / "paper.toml")
    calls = []

    def fake_optimise(s):
        calls.append(s)
        return {"answer": len(calls)}

    cache = tmp_path / "out" / "cache"
    assert memo.cached_optimise(study, cache, fake_optimise) == {"answer": 1}
    assert memo.cached_optimise(study, cache, fake_optimise) == {"answer": 1}  # signed: read back
    assert len(calls) == 1
    (path,) = (cache / memo.MEMO_DIR).glob("optimise-*.pkl")

    class Boom:
        def __reduce__(self):
            return (pytest.fail, ("a planted pickle was loaded",))

    path.write_bytes(b"x" * 32 + pickle.dumps(Boom()))  # a forged signature
    assert memo.cached_optimise(study, cache, fake_optimise) == {"answer": 2}  # recomputed instead
    memo._signing_key.cache_clear()
