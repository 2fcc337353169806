"""Study runs started from the page or ``POST /api/runs``: a queue, one run at a time, each in
its own child process (``explorer.run_pipeline`` on the study's backend: loky, or Dask when the
study's ``[execution]`` and the server's ``--scheduler from-study`` say so), into its own
output directory under the workspace's ``runs/`` (the directory's lock and cache as
``explorer run``). A child that dies (killed, out of memory, a crash in compiled code) fails its
job; the server goes on. :meth:`JobQueue.shutdown` ends the child within seconds.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import re
import signal
import sys
import threading
import time
from pathlib import Path

__all__ = ["JobQueue", "job_main", "RESULT_FILES"]

#: files of a finished run the page links to (when present)
RESULT_FILES = (
    "report.html",
    "recommendation.json",
    "confirmed.csv",
    "ranked.csv",
    "requirements.csv",
    "study.json",
)

#: seconds a child is given to stop after SIGTERM before it is killed
STOP_GRACE_S = 3.0


def job_main(study_file: str, out_dir: str, backend, jobs, scheduler, log_path: str) -> None:
    """The child process: run the study into ``out_dir``; stdout and stderr to ``log_path``;
    exit status 0 (done), 1 (a user error: its one line is the log's last), 2 (anything else)."""
    log = open(log_path, "a", buffering=1, encoding="utf-8")  # noqa: SIM115 (the process's own)
    os.dup2(log.fileno(), 1)
    os.dup2(log.fileno(), 2)
    sys.stdout = sys.stderr = log
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the server stops us (SIGTERM) on Ctrl-C
    import explorer
    from explorer.core.errors import ExplorerError

    try:
        study = explorer.load_study(study_file)
        explorer.run_pipeline(study, out_dir, backend=backend, jobs=jobs, scheduler=scheduler, progress=False)
        print("explorer serve: run finished", flush=True)
    except ExplorerError as exc:
        print(f"error: {exc}", flush=True)
        log.flush()
        os._exit(1)
    except BaseException as exc:  # noqa: BLE001 (the job's failure, reported in its log)
        print(f"error: {type(exc).__name__}: {exc}", flush=True)
        log.flush()
        os._exit(2)
    log.flush()
    os._exit(0)


def _last_line(path: Path) -> str:
    try:
        with open(path, "rb") as f:
            f.seek(0, 2)
            f.seek(max(0, f.tell() - 4096))
            lines = [ln for ln in f.read().decode("utf-8", "replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    return lines[-1][:300] if lines else ""


class Job:
    def __init__(self, jid: str, out_dir: Path, study_file: Path, name: str, expected: int):
        self.id, self.out_dir, self.study_file, self.name = jid, out_dir, study_file, name
        self.status = "queued"
        self.error = ""
        self.expected = expected
        self.created = time.time()
        self.started = self.finished = None
        self.process = None

    @property
    def log(self) -> Path:
        return self.out_dir.parent / f"{self.id}.log"

    def progress(self) -> dict:
        done = len(list((self.out_dir / "cache").glob("*.json"))) if self.out_dir.is_dir() else 0
        frac = 1.0 if self.status == "done" else (min(done / self.expected, 0.99) if self.expected else 0.0)
        return {
            "simulations": done,
            "expected": self.expected,
            "fraction": frac,
            "last_line": _last_line(self.log),
        }

    def files(self) -> dict:
        if self.status != "done":
            return {}
        out = {name: f"/runs/{self.id}/{name}" for name in RESULT_FILES if (self.out_dir / name).is_file()}
        for p in sorted(self.out_dir.glob("datasheet*/*.html")):
            out[str(p.relative_to(self.out_dir))] = f"/runs/{self.id}/{p.relative_to(self.out_dir)}"
        return out

    def recommendation(self) -> dict | None:
        try:
            return json.loads((self.out_dir / "recommendation.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None

    def to_json(self) -> dict:
        return {
            "id": self.id,
            "study": self.name,
            "status": self.status,
            "error": self.error,
            "progress": self.progress(),
            "files": self.files(),
            "out_dir": str(self.out_dir),
            "pid": self.process.pid if self.process is not None and self.status == "running" else None,
        }


class JobQueue:
    """Jobs in order, one at a time (a run takes the machine's cores), each in a child process."""

    def __init__(self, runs_dir: Path, *, backend=None, jobs=None, scheduler=None, max_jobs: int = 100):
        self.dir = Path(runs_dir)
        self.backend, self.jobs, self.scheduler = backend, jobs, scheduler
        self.max_jobs = max_jobs
        self._jobs: dict[str, Job] = {}
        self._queue: list[Job] = []
        self._cv = threading.Condition()
        self._stopping = False
        self._n = 0
        self._ctx = mp.get_context("spawn")  # a fresh interpreter: no server threads or locks inherited
        self._worker = threading.Thread(target=self._loop, name="explorer-serve-jobs", daemon=True)
        self._worker.start()

    def submit(self, study, text: str) -> Job:
        """Queue a run of ``study`` (parsed: its errors are the caller's 4xx), from its TOML
        ``text`` (written beside the run, so that the child reads it as a study file)."""
        from explorer.core.errors import StudyError

        with self._cv:
            if self._stopping:
                raise StudyError("the server is stopping")
            if sum(1 for j in self._jobs.values() if j.status in ("queued", "running")) >= self.max_jobs:
                raise StudyError(f"{self.max_jobs} runs are queued already: wait for one to finish")
            self._n += 1
            name = re.sub(r"[^A-Za-z0-9_.-]+", "_", study.name or "study")[:40] or "study"
            jid = f"{self._n:03d}-{name}"
        self.dir.mkdir(parents=True, exist_ok=True)
        study_file = self.dir / f"{jid}.toml"
        study_file.write_text(text, encoding="utf-8")
        tests = len(study.tests.steps) + len(study.tests.sines) if hasattr(study.tests, "steps") else 0
        job = Job(jid, self.dir / jid, study_file, study.name, max(1, study.ranking.top_k) * max(tests, 1))
        with self._cv:
            self._jobs[jid] = job
            self._queue.append(job)
            self._cv.notify_all()
        return job

    def add_existing(self, out_dir, name: str) -> Job:
        """A results directory of ``explorer run`` shown as a finished job (read-only)."""
        job = Job("results", Path(out_dir), Path(out_dir) / "study.json", name, 0)
        job.status = "done"
        with self._cv:
            self._jobs[job.id] = job
        return job

    def get(self, jid: str) -> Job | None:
        return self._jobs.get(jid)

    def all(self) -> list[Job]:
        return list(self._jobs.values())

    def _loop(self) -> None:
        while True:
            with self._cv:
                while not self._queue and not self._stopping:
                    self._cv.wait()
                if self._stopping:
                    return
                job = self._queue.pop(0)
                job.status, job.started = "running", time.time()
            self._run(job)

    def _run(self, job: Job) -> None:
        try:
            p = self._ctx.Process(
                target=job_main,
                args=(
                    str(job.study_file),
                    str(job.out_dir),
                    self.backend,
                    self.jobs,
                    self.scheduler,
                    str(job.log),
                ),
                daemon=False,
            )
            with self._cv:
                if self._stopping:
                    job.status, job.error = "failed", "the server stopped"
                    return
                p.start()
                job.process = p
            p.join()
            code = p.exitcode
        except Exception as exc:  # the child could not start: the job's failure
            job.status, job.error, job.finished = "failed", f"{type(exc).__name__}: {exc}", time.time()
            return
        job.finished = time.time()
        if code == 0:
            job.status = "done"
            return
        last = _last_line(job.log)
        if code is not None and code < 0:
            error = f"the run's process died ({signal.Signals(-code).name})" + (
                f"; last output: {last}" if last else ""
            )
        else:
            error = last.removeprefix("error: ") or f"the run's process exited with status {code}"
        # the error before the status: a reader that sees "failed" (another thread) sees why
        job.error = error
        job.status = "failed"

    def shutdown(self, timeout: float = STOP_GRACE_S) -> None:
        """Stop the queue and end the running child (SIGTERM, then SIGKILL after ``timeout``)."""
        with self._cv:
            self._stopping = True
            for j in self._queue:
                j.status, j.error = "failed", "the server stopped"
            self._queue.clear()
            self._cv.notify_all()
            running = [j for j in self._jobs.values() if j.process is not None and j.process.is_alive()]
        for j in running:
            j.process.terminate()
        end = time.monotonic() + timeout
        for j in running:
            j.process.join(max(0.0, end - time.monotonic()))
            if j.process.is_alive():
                j.process.kill()
                j.process.join(1.0)
            j.status, j.error = "failed", "the server stopped"
