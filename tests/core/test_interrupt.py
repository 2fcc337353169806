"""Ctrl-C that numba does not swallow (explorer.core.interrupt): a run stops within seconds, and
a handled interrupt is forgotten."""

from __future__ import annotations

import subprocess
import sys

import pytest
from helpers.cli import default_sigint


def _stored(out) -> int:
    """Files of the run's cache (the records of simulations, band runs and tunings, which this
    process writes) and of its time histories (which the workers write)."""
    return sum(1 for d in ("cache", "histories") for f in (out / d).rglob("*") if f.is_file())


def _ctrl_c_after_the_first_band_run(study_file, out, wait_s: float = 120.0):
    """``explorer run study_file --out out``, sent SIGINT 0.3 s after its first band run is
    stored: (return code, stderr, seconds from the signal to the exit, records stored at the
    exit, records stored 3 s later)."""
    import signal
    import time

    run = subprocess.Popen(
        [sys.executable, "-m", "explorer.cli", "run", str(study_file), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
    )
    try:
        deadline = time.monotonic() + wait_s
        while (
            time.monotonic() < deadline
            and run.poll() is None
            and not any((out / "cache" / "bands").glob("*.json"))
        ):
            time.sleep(0.02)
        assert run.poll() is None, "the run ended before its first band run was stored: make it longer"
        time.sleep(0.3)  # inside the simulations now
        t = time.monotonic()
        run.send_signal(signal.SIGINT)
        _, stderr = run.communicate(timeout=30)
        took = time.monotonic() - t
        stored = _stored(out)
        time.sleep(3.0)
    finally:
        if run.poll() is None:
            run.kill()
    return run.returncode, stderr, took, stored, _stored(out)


def _assert_stopped(out, code, stderr, took):
    assert code == 130, (code, stderr[-2000:])
    assert took < 10, took
    assert "interrupted" in stderr and "Traceback" not in stderr, stderr[-2000:]
    assert not (out / "ranked.csv").exists()  # it stopped: no outputs written


@pytest.mark.slow
@pytest.mark.timed
@pytest.mark.parametrize("backend", ["serial", "loky", "dask"])
def test_ctrl_c_during_simulations_stops_the_run(tmp_path, backend, one_step_study_file):
    """Ctrl-C while simulations run stops ``explorer run`` within seconds, exit status 130 and one
    line, no traceback. A SIGINT landing in a compiled simulation was lost in numba's boxing of
    its result and the run carried on to the end (explorer.core.interrupt); under loky the pool's
    background batch is cancelled too, and on dask the run's LocalCluster is closed."""
    p = one_step_study_file(
        f'[execution]\nbackend = "{backend}"\njobs = 2\nmin_parallel = 0\n'
        '[unknowns]\nsamples = 64\n[tuning]\nmode = "fixed"\n',
    )
    # 3 designs x 2 tests x 65 band points: several seconds of simulations after the first band run
    p.write_text(
        p.read_text()
        .replace("top_k = 1", "top_k = 3")
        .replace('steps = ["50 %"]', 'steps = ["50 %", "100 %"]')
        .replace("step_repeats = 1", "step_repeats = 3")
    )
    out = tmp_path / "o"
    code, stderr, took, stored, later = _ctrl_c_after_the_first_band_run(p, out)
    _assert_stopped(out, code, stderr, took)
    assert later == stored  # nothing ran on after the run had stopped


@pytest.mark.slow
@pytest.mark.timed
@pytest.mark.parametrize("backend", ["loky", "dask"])
def test_ctrl_c_during_a_search_round_stops_the_run_and_its_workers(tmp_path, backend):
    """Ctrl-C while a streamed search round runs on the pool (the designs' tunings, tests and
    band runs in its queue) stops ``explorer run`` within seconds, exit status 130 and one line,
    and nothing runs on after it: no record is stored once the command has returned (loky's
    workers are ended; dask's LocalCluster is closed with the run)."""
    from helpers.study_files import SMALL_AUTO

    p = tmp_path / "s.toml"
    p.write_text(
        SMALL_AUTO.replace("top_k = 1", "top_k = 2")
        .replace("max_simulations = 20", "max_simulations = 60")
        .replace("samples = 2", "samples = 32")
        + f'[search]\nbudget = 3000\nround_size = 4\n[execution]\nbackend = "{backend}"\njobs = 2\n'
    )
    out = tmp_path / "o"
    code, stderr, took, stored, later = _ctrl_c_after_the_first_band_run(p, out, wait_s=180.0)
    _assert_stopped(out, code, stderr, took)
    assert later == stored  # nothing ran on after the run had stopped


def test_a_handled_ctrl_c_is_forgotten(capsys):
    """The recorded SIGINT (explorer.core.interrupt) makes every later simulation raise until it is
    handled; the command line forgets it once it has reported the interrupt, so that a later
    call in the same process (these tests, a notebook) runs normally."""
    import signal

    from explorer.cli.commands import main
    from explorer.core import interrupt as _interrupt

    previous = signal.getsignal(signal.SIGINT)
    try:
        # Python's own handler first: a process started in the background by a shell without job
        # control inherits SIGINT ignored, and install() then leaves it so (a background job)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        _interrupt.install()
        with pytest.raises(KeyboardInterrupt):
            # raised in this (the main) thread: os.kill may hand it to another thread of the
            # process (a library's monitor thread), and the handler then runs later
            signal.raise_signal(signal.SIGINT)
            for _ in range(1000):  # the handler runs at the next bytecode
                pass
        assert _interrupt.pending()
        with pytest.raises(KeyboardInterrupt):
            _interrupt.check()
        assert main(["catalog"]) == 0  # a new command forgets what was recorded before it
        assert not _interrupt.pending()
        _interrupt.check()  # no longer raises
    finally:
        signal.signal(signal.SIGINT, previous)
        _interrupt.forget()
