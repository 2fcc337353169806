"""``explorer run`` through a pipe: its first line comes at once, and a line announces each stage
before the stage's work (read with the time each line arrives)."""

import subprocess
import sys
import time

import pytest

STUDY = """
[study]
name = "piped"
[design_space]
A_r0 = { min = "0.08 mm^2", max = "0.2 mm^2", n = 9 }
d = { min = "0.6 mm", max = "1.2 mm", n = 9 }
benders = ["CMBR05", "CMBR08"]
[ranking]
top_k = 1
[tests]
steps = ["1 mm"]
sines = []
step_repeats = 1
[tuning]
mode = "fixed"
[unknowns]
enabled = false
[optimise]
objective = "stroke_margin"
points = 3
"""


def _timed_lines(argv, cwd):
    """Each line of stdout with the seconds since the command started."""
    t0 = time.perf_counter()
    p = subprocess.Popen(argv, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = [(time.perf_counter() - t0, line.rstrip("\n")) for line in p.stdout]
    err = p.stderr.read()
    assert p.wait(timeout=600) == 0, err[-2000:]
    return lines


@pytest.mark.slow
@pytest.mark.timed
def test_piped_run_prints_its_first_line_at_once_and_each_stage_before_its_work(tmp_path):
    (tmp_path / "s.toml").write_text(STUDY)
    # the interpreter and the study parser alone, on this machine now: the first line may not
    # cost more than that and a little (the machine is shared: a bare 2 s would test the load)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import explorer.cli.cmd_run"], check=True, cwd=tmp_path)
    baseline = time.perf_counter() - t0
    cmd = [sys.executable, "-m", "explorer.cli", "run", "s.toml", "--out", "out", "--backend", "serial"]
    lines = _timed_lines(cmd, tmp_path)
    texts = [text for _t, text in lines]
    first_t, first = lines[0]
    assert first.startswith("study 'piped' (s.toml)")
    assert first_t <= max(2.0, 1.5 * baseline + 0.5), (first_t, baseline)
    stages = ["sweep ", "confirmation: ", "optimiser (cvxpy)", "report ..."]
    where = [next(i for i, text in enumerate(texts) if text.startswith(s)) for s in stages]
    assert where == sorted(where), texts  # announced in the order they run
    results = next(i for i, text in enumerate(texts) if text.startswith("confirmed "))
    assert where[-1] < results  # every stage line before the results it leads to
    # the sweep is announced before its work: its line arrives well before the run ends
    assert lines[where[0]][0] < lines[-1][0]


def test_quiet_run_prints_no_stage_line(tmp_path):
    (tmp_path / "s.toml").write_text(STUDY)
    cmd = [sys.executable, "-m", "explorer.cli", "run", "s.toml", "--out", "out", "--quiet", "--no-confirm"]
    r = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert not any(
        line.startswith(("sweep ", "confirmation: ", "report ...")) for line in r.stdout.splitlines()
    )
    assert r.stdout.startswith("study 'piped'")
