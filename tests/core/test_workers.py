"""Worker processes die with the run that started them (explorer.core.workers)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from explorer.core import workers  # workers._alive: a zombie has exited


def _children(pid: int) -> list[int]:
    """Every descendant of ``pid`` (from /proc)."""
    parents = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat_ = Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            parents[int(d)] = int(stat_.rsplit(")", 1)[1].split()[1])
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parents.items() if pp == p]
        out += kids
        todo += kids
    return out


@pytest.mark.slow
@pytest.mark.timed
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc (Linux)")
def test_workers_die_with_a_killed_run(tmp_path, one_step_study_file):
    """Defect 11: after kill -9 of ``explorer run`` with a real loky pool (min_parallel = 0),
    no worker or resource tracker of that run is alive 5 s later (they lived on for minutes)."""
    import signal
    import time

    p = one_step_study_file('[execution]\nbackend = "loky"\njobs = 2\nmin_parallel = 0\n')
    text = p.read_text().replace("top_k = 1", "top_k = 40").replace("sines = []", 'sines = ["5 Hz"]')
    text = text.replace(
        'A_r0 = { min = "0.08 mm^2", max = "0.2 mm^2", n = 13 }',
        'A_r0 = { min = "0.08 mm^2", max = "0.3 mm^2", n = 60 }',
    )
    p.write_text(text)
    run = subprocess.Popen(
        [sys.executable, "-m", "explorer.cli", "run", str(p), "--out", str(tmp_path / "o")],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    kids: list[int] = []
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and run.poll() is None:
            kids = _children(run.pid)
            cmds = [Path(f"/proc/{k}/cmdline").read_bytes() for k in kids if workers._alive(k)]
            if sum(b"loky" in c and b"resource_tracker" not in c for c in cmds) >= 2:
                time.sleep(0.5)
                kids = _children(run.pid)
                break
            time.sleep(0.1)
        assert run.poll() is None, "the run ended before its workers could be seen: make it longer"
        assert len(kids) >= 2, kids
        os.kill(run.pid, signal.SIGKILL)
        run.wait(timeout=30)
        time.sleep(5)
        alive = [k for k in kids if workers._alive(k)]
        assert not alive, [Path(f"/proc/{k}/cmdline").read_bytes()[:120] for k in alive]
        # nobody holds the dead run's stdout any more: reading it reaches end-of-file (a stray
        # worker holding the pipe would block the read: read in a thread, with a deadline)
        import threading

        got: list[bytes] = []
        reader = threading.Thread(target=lambda: got.append(run.stdout.read()), daemon=True)
        reader.start()
        reader.join(timeout=30)
        assert not reader.is_alive(), "the dead run's stdout is still held open (no end-of-file in 30 s)"
        assert got and isinstance(got[0], bytes), got
    finally:
        if run.poll() is None:
            run.kill()
        for k in set(kids) | set(_children(run.pid)):  # orphans too, should the test fail
            try:
                os.kill(k, signal.SIGKILL)
            except ProcessLookupError:
                pass
        run.stdout.close()


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc (Linux)")
def test_a_zombie_run_counts_as_exited_and_its_workers_end():
    """A killed run that its parent has not reaped yet is a zombie: ``os.kill(pid, 0)`` still
    finds it. A worker that starts in that moment is re-parented to init already, so its parent
    never changes again; before, it took the zombie for a live run and lived on (the kill -9
    test failed so on a loaded machine). Now the zombie counts as exited, and a worker whose
    run exits ends within a few polls even though its own parent stays the same."""
    import signal
    import time

    run = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    worker = None
    try:
        assert workers._alive(run.pid)
        os.kill(run.pid, signal.SIGKILL)
        deadline = time.monotonic() + 10
        while (
            time.monotonic() < deadline
            and Path(f"/proc/{run.pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
        ):
            time.sleep(0.01)
        assert not workers._alive(run.pid), "a zombie is not a live run"
        # a worker of that run whose parent (this process) lives on: it must end by the run
        code = (
            "import time; from explorer.core.workers import _watch; import threading; "
            f"threading.Thread(target=_watch, args=({os.getpid()}, {run.pid}), daemon=True).start(); "
            "time.sleep(30)"
        )
        worker = subprocess.Popen([sys.executable, "-c", code])
        worker.wait(timeout=20)
        assert worker.returncode == 1  # ended by the watch (os._exit(1)), not by its sleep
    finally:
        run.wait()
        if worker is not None and worker.poll() is None:
            worker.kill()
            worker.wait()
    assert workers._alive(os.getpid())


def test_the_full_models_compiled_calls_release_the_gil():
    """The parent watch is a Python thread: it runs during a worker's simulation only if the
    integrator and the auxiliary histories, the long compiled calls of a run, release the GIL
    (numba's nogil). A worker deep in one long integration then still notices its run's death."""
    from explorer.physics.transient.solver import rodas4
    from explorer.physics.transient.system import _aux_history, _metric_aux

    for fn in (rodas4, _aux_history, _metric_aux):
        assert fn.targetoptions.get("nogil") is True, fn.__name__
