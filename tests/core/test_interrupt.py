"""Ctrl-C that numba does not swallow (explorer.core.interrupt): a run stops within seconds, and
a handled interrupt is forgotten."""

from __future__ import annotations

import subprocess
import sys

import pytest


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["serial", "loky"])
def test_ctrl_c_during_simulations_stops_the_run(tmp_path, backend, one_step_study_file):
    """Ctrl-C while simulations run stops ``explorer run`` within seconds, exit status 130 and one
    line, no traceback. A SIGINT landing in a compiled simulation was lost in numba's boxing of
    its result and the run carried on to the end (explorer.core.interrupt); under loky the pool's
    background batch is cancelled too."""
    import signal
    import time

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
    run = subprocess.Popen(
        [sys.executable, "-m", "explorer.cli", "run", str(p), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 120
        while (
            time.monotonic() < deadline
            and run.poll() is None
            and not any((out / "cache" / "bands").glob("*.json"))
        ):
            time.sleep(0.02)
        assert run.poll() is None, "the run ended before its first band run was stored: make it longer"
        time.sleep(0.3)  # inside the bands' simulations now
        t = time.monotonic()
        run.send_signal(signal.SIGINT)
        stdout, stderr = run.communicate(timeout=30)
        took = time.monotonic() - t
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 130, (run.returncode, stderr[-2000:])
    assert took < 10, took
    assert "interrupted" in stderr and "Traceback" not in stderr, stderr[-2000:]
    assert not (out / "ranked.csv").exists()  # it stopped: no outputs written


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
