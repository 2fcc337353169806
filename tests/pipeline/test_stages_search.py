"""The closed loop through the whole run, on a small study: rounds of designs through the full
model until top_k pass on every repeat and across the band; the answer and its trade-offs, each
row checked by rerunning the study it relaxes."""

import json
import os

import pandas as pd
import pytest
from helpers.study_files import SMALL_AUTO, SMALL_GRID

import explorer
from explorer.pipeline import controllers, executors, run_pipeline

STUDY = f"""
[study]
name = "loop"
{SMALL_GRID}[tests]
steps = ["1 mm"]
sines = ["50 Hz"]
step_repeats = 2
sine_cycles = 1
sine_settling_cycles = 1
[requirements]
rise_time_ms = "<= 7"
overshoot_pct = "OVERSHOOT"
[tuning]
mode = "fixed"
[unknowns]
samples = 4
[search]
budget = 200
round_size = 3
"""


def _run(tmp_path, name, overshoot, extra=""):
    p = tmp_path / f"{name}.toml"
    p.write_text(STUDY.replace('"OVERSHOOT"', f'"{overshoot}"\n{extra}'))
    out = tmp_path / name
    res = run_pipeline(explorer.load_study(p), out, backend="serial", report=False, progress=False)
    return res, json.loads((out / "recommendation.json").read_text())


def _bound(record) -> str:
    """A relaxed requirement's record as the study file writes its bound (a TOML inline table)."""
    parts = [f"{k} = {record[k]!r}" for k in ("min", "max") if record[k] is not None]
    return "{ " + ", ".join(parts) + " }" if parts else '"off"'  # relaxed away: no bound


def _meets_every_row(out, rank) -> bool:
    """Every requirement of the design met in requirements.csv, read as a user would."""
    req = pd.read_csv(out / "requirements.csv")
    mine = req[req["rank"] == rank]
    return len(mine) > 0 and (mine["verdict"] == "met").all()


@pytest.mark.slow
def test_the_loop_finds_passing_designs_the_first_round_missed(tmp_path):
    res, rec = _run(tmp_path, "meets", "<= 10")
    s = res.search
    first = set(s.rounds[0].ranks)
    assert s.n_rounds >= 2
    assert len(first & set(s.passing)) < 2  # the first round alone did not give top_k passing designs
    assert set(s.passing) - first  # a later round found one
    assert rec["status"] == "meets" and rec["trade_offs"] == []
    assert rec["design"]["rank"] in s.passing
    assert _meets_every_row(tmp_path / "meets", rec["design"]["rank"])
    # the confirmation table holds every design the search confirmed
    confirmed = pd.read_csv(tmp_path / "meets" / "confirmed.csv")
    assert {r for rd in s.rounds for r in rd.ranks} <= set(confirmed["rank"])


@pytest.mark.slow
def test_no_design_meets_and_each_trade_off_is_checked_by_rerunning_its_relaxed_study(tmp_path):
    res, rec = _run(tmp_path, "strict", "<= 0.001")
    assert rec["status"] == "no design meets"
    assert rec["nearest_miss"] is not None
    rows = [r for r in rec["trade_offs"] if r.get("design") and r.get("kind") == "requirement"]
    assert rows, rec["trade_offs"]
    for row in rows:  # each row: the study with what it relaxes, run again, its design confirmed by name
        extra = "\n".join(
            [f"{r['requirement']} = {_bound(r)}" for r in row["relaxed_requirements"]]
            + [f'{name} = "off"' for name in row["removed_requirements"]]  # switched off: no bound admits it
        )
        d = row["design"]
        extra += (
            f'\n[[reference_designs]]\nname = "admitted"\nA_r0 = "{d["A_r0_mm2"]!r} mm^2"\n'
            f'd = "{d["d_mm"]!r} mm"\nbender = "{d["bender"]}"\nx0 = "{d["x0_mm"]!r} mm"\n'
        )
        name = f"relaxed_{row['relaxes']}"
        res2, rec2 = _run(tmp_path, name, "<= 0.001", extra)
        # the admitted design itself, confirmed again as a reference design of the relaxed study
        # (the relaxed study's own search may stop on other designs first): every requirement met,
        # on every repeat, and at the band's worst case
        ref = pd.read_csv(tmp_path / name / "confirmed.csv").query("source == 'reference'")
        assert len(ref) == 1 and _meets_every_row(tmp_path / name, int(ref["rank"].iloc[0])), row
        if "robust_status" in ref.columns:
            assert ref["robust_status"].iloc[0] == "pass", (row, ref.filter(like="robust").iloc[0].to_dict())


@pytest.mark.slow
def test_a_rerun_reads_the_surrogate_fits_back_and_follows_the_same_path(tmp_path, monkeypatch):
    """Each round's fitted surrogate is kept in cache/memo/ (signed, keyed by its training data,
    the code and scikit-learn's version): a rerun with nothing changed fits none and picks the
    same rounds."""
    res, rec = _run(tmp_path, "memo", "<= 10")
    fits = sorted((tmp_path / "memo" / "cache" / "memo").glob("surrogate-*.pkl"))
    assert res.search.n_rounds >= 2 and len(fits) == res.search.n_rounds - 1  # one fit per later round

    from explorer.analysis.search import surrogate

    def refuse(self, X, margins, **kw):
        raise AssertionError("a rerun fitted the surrogate again")

    monkeypatch.setattr(surrogate.Surrogate, "fit", refuse)
    again, rec2 = _run(tmp_path, "memo", "<= 10")
    assert [rd.ranks for rd in again.search.rounds] == [rd.ranks for rd in res.search.rounds]
    assert rec2["status"] == rec["status"] and rec2["design"] == rec["design"]


def test_the_reference_designs_are_tuned_in_the_first_rounds_batch_and_once(tmp_path, monkeypatch):
    """A reference design's controller is tuned beside the first round's designs, in the same
    batch (alone after the loop it held one worker while the other idled), and not again after
    the loop: its record is read back from the cache. It takes no part in the rounds."""
    from explorer.pipeline import controllers, stages

    batches, tuned_here = [], []
    real_batch, real_one = stages.tune_tasks, controllers._tune_one

    def batch(study, tasks, *a, **kw):
        batches.append(sorted({t.rank for t in tasks}))
        return real_batch(study, tasks, *a, **kw)

    def one(system, *a, **kw):
        tuned_here.append(system)
        return real_one(system, *a, **kw)

    monkeypatch.setattr(stages, "tune_tasks", batch)
    monkeypatch.setattr(controllers, "_tune_one", one)
    p = tmp_path / "refs.toml"
    p.write_text(
        SMALL_AUTO.replace('name = "small_auto"', 'name = "refs"')
        + "[search]\nbudget = 80\nround_size = 2\n"
        + '[[reference_designs]]\nname = "paper"\nA_r0 = "0.1 mm^2"\nd = "1 mm"\nbender = "CMBR08"\nx0 = "fail-safe"\n'
    )
    res = run_pipeline(
        explorer.load_study(p), tmp_path / "refs", backend="serial", report=False, progress=False
    )
    ref = [r for r in res.tuned if r < 0]
    rounds = [r for rd in res.search.rounds for r in rd.ranks]
    assert ref and rounds and all(r not in rounds for r in ref)
    first = [int(r) for r in res.search.rounds[0].ranks]
    assert batches[0] == sorted(first + ref)  # tuned with the first round, in one batch
    assert res.tuned[ref[0]]["mode"] == "auto" and res.tuned[ref[0]]["success"]
    # every design tuned once: the rounds' designs, the references and the optimum (if any)
    assert len(tuned_here) == len(set(rounds) | set(res.tuned))
    # the budget counts the rounds' designs alone: each its tests, band and own tuning
    assert sorted(res.search.outcomes) == sorted(rounds)
    assert res.search.simulations == sum(o.simulations for o in res.search.outcomes.values())
    spent = {r: res.tuned[r]["n_simulations"] for r in rounds}
    assert all(res.search.outcomes[r].simulations > spent[r] for r in rounds)


def _tables_without_clocks(out) -> dict:
    names = ["search.csv", "requirements.csv", "confirmed.csv", "bands.csv", "ranked.csv"]
    got = {}
    for n in names:
        t = pd.read_csv(out / n)
        got[n] = t[[c for c in t.columns if not c.startswith(("wall_s", "time_s"))]]
    return got


def _pool_study(tmp_path, name):
    """SMALL_AUTO with two designs to find, a small budget and rounds of two."""
    p = tmp_path / f"{name}.toml"
    p.write_text(
        SMALL_AUTO.replace('name = "small_auto"', f'name = "{name}"').replace("top_k = 1", "top_k = 2")
        + "[search]\nbudget = 150\nround_size = 2\n"
    )
    return explorer.load_study(p)


def _assert_same_loop(tmp_path, runs, other):
    """The ``other`` backend's loop is the serial one's: rounds, outcomes, tables and answer."""
    s, o = runs["serial"].search, runs[other].search
    assert s.n_rounds >= 2 and [rd.ranks for rd in o.rounds] == [rd.ranks for rd in s.rounds]
    assert o.simulations == s.simulations and o.passing == s.passing and o.stop == s.stop
    a, b = _tables_without_clocks(tmp_path / "serial"), _tables_without_clocks(tmp_path / other)
    for name in a:
        pd.testing.assert_frame_equal(a[name], b[name], obj=name)
    rec = {k: json.loads((tmp_path / k / "recommendation.json").read_text()) for k in runs}
    for field in ("status", "design", "trade_offs"):
        assert rec[other][field] == rec["serial"][field], field


@pytest.mark.slow
def test_the_loop_on_the_pool_streams_its_rounds_and_answers_as_the_serial_loop(tmp_path, monkeypatch):
    """On loky each round is streamed (a design's tests and band runs start as soon as its own
    tuning is known; its band is assembled while the pool runs the others'): the rounds, the
    outcomes, the tables and the answer are the serial loop's, value for value. The rounds leave
    an error's cancelling to loky_executor (futures cancelled before it ends the workers break
    loky's shutdown: test_an_error_in_a_streamed_round_on_loky_ends_its_workers_and_returns)."""
    from explorer.pipeline import stages

    calls, real_stream = [], stages.stream_round
    monkeypatch.setattr(stages, "stream_round", lambda *a, **kw: calls.append(kw) or real_stream(*a, **kw))
    study = _pool_study(tmp_path, "pool")
    runs = {
        backend: run_pipeline(
            study, tmp_path / backend, backend=backend, jobs=2, report=False, progress=False
        )
        for backend in ("serial", "loky")
    }
    assert "search_rounds_s" in runs["loky"].timings  # streamed on the pool
    assert len(calls) == runs["loky"].search.n_rounds
    assert all(kw["chunk"] == 1 and kw["shared_files"] and not kw["cancel_on_error"] for kw in calls)
    assert "search_rounds_s" not in runs["serial"].timings  # stage by stage
    _assert_same_loop(tmp_path, runs, "loky")


@pytest.mark.slow
def test_the_loop_on_dask_tunes_on_the_workers_and_answers_as_the_serial_loop(tmp_path, monkeypatch):
    """On dask each round is streamed on the cluster as on loky: each design's tuning (most of a
    round's simulations) a task, then its tests and band runs, DASK_STREAM_CHUNK to a task, as
    soon as its tuning is known. The answer is the serial loop's, value for value; no design is
    tuned in this process (before, it tuned every design itself); the run opens one cluster,
    not one per call."""
    from explorer.pipeline import stages

    study = _pool_study(tmp_path, "dask")
    opened, tuned_here, chunks = [], {}, []
    real_open, real_tune, real_stream = executors._open_dask, controllers._tune_one, stages.stream_round
    monkeypatch.setattr(executors, "_open_dask", lambda *a: opened.append(a) or real_open(*a))
    monkeypatch.setattr(
        stages, "stream_round", lambda *a, **kw: chunks.append(kw["chunk"]) or real_stream(*a, **kw)
    )

    def spy(*args):  # sent to a worker, it appends to the worker's copy of the list
        here.append(os.getpid())
        return real_tune(*args)

    runs = {}
    for backend in ("dask", "serial"):
        here = tuned_here[backend] = []
        monkeypatch.setattr(controllers, "_tune_one", spy)
        runs[backend] = run_pipeline(
            study, tmp_path / backend, backend=backend, jobs=2, report=False, progress=False
        )
    assert opened == [(2, None)]  # one LocalCluster of 2 workers for the whole run
    assert chunks == [executors.DASK_STREAM_CHUNK] * runs["dask"].search.n_rounds  # every round streamed
    assert tuned_here["dask"] == []  # every design tuned on the cluster
    assert len(tuned_here["serial"]) == len(runs["serial"].tuned)  # the spy sees a tuning here
    _assert_same_loop(tmp_path, runs, "dask")
