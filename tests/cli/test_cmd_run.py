"""``explorer run`` end to end: outputs, exit statuses (no feasible design, failures, the yield not
met), one-line errors for bad output paths and schedulers, the console summary."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from helpers.cli import one_line_user_error, run_cli, run_explorer
from helpers.columns import DESIGN_COLUMNS
from helpers.design_core import design_core_samples
from helpers.paths import PAPER, ROOT
from helpers.sandbox import read_only_runner
from helpers.study_files import write

import explorer
from explorer.analysis.robust.tolerances import draw_samples, study_tolerances
from explorer.core.errors import EXIT_NO_DESIGN_MEETS, EXIT_YIELD_NOT_MET
from explorer.inputs.study.tolerances import PARAMETERS


@pytest.mark.slow
def test_cli_run_writes_outputs(tmp_path):
    """The paper's study with a short search (two rounds: the outputs and the exit status are the
    point; CI's own run of the study as shipped checks its exit status against its answer too)."""
    import re

    text, n = re.subn(r"(?m)^budget = \d+", "budget = 1600", PAPER.read_text(encoding="utf-8"))
    assert n == 1
    study = write(tmp_path, text, name="paper.toml")
    out = tmp_path / "out"
    r = run_cli("run", study, "--out", out)
    # the exit status says what recommendation.json's status says: 0 when a design meets every
    # requirement, 5 when one passes the full model and only the yield is short, else 6
    rec = json.loads((out / "recommendation.json").read_text())
    passing = rec["search"]["full_model_passing"]
    expected = 0 if rec["status"] == "meets" else (EXIT_YIELD_NOT_MET if passing else EXIT_NO_DESIGN_MEETS)
    assert r.returncode == expected, r.stderr
    assert ("completed with 0 failures" in r.stdout) == (rec["status"] == "meets")
    if rec["status"] != "meets":  # the nearest miss and at least one computed trade-off row
        assert rec["nearest_miss"] and rec["trade_offs"]
    import pandas as pd

    ranked = pd.read_csv(out / "ranked.csv")
    for col in (*DESIGN_COLUMNS, "pareto_rank"):
        assert col in ranked.columns
    resolved = json.loads((out / "study.json").read_text())
    assert len(resolved["hash"]) == 64
    assert "feasible" in r.stdout and str(out / "ranked.csv") in r.stdout
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.slow
def test_cli_bad_study_writes_nothing(tmp_path):
    bad = write(tmp_path, '[main_stage]\nspool_diameter = "7 bar"\n')
    out = tmp_path / "out"
    r = run_cli("run", bad, "--out", out)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert not out.exists()


# ---- item 5: a valid study with no feasible design ----------------------------------------------


@pytest.fixture(scope="module")
def impossible(tmp_path_factory):
    """The paper's study with A_r0 below the smallest that gives an operating point (docs/model.md: p_r
    reaches p_T near 0.063 mm²): valid, and no design is feasible."""
    d = tmp_path_factory.mktemp("impossible")
    text = (ROOT / "studies" / "paper.toml").read_text(encoding="utf-8")
    import re

    text, n = re.subn(
        r"(?m)^A_r0 = \{[^}]*\}", 'A_r0 = { min = "0.02 mm^2", max = "0.06 mm^2", n = 21 }', text
    )
    assert n == 1
    path = d / "impossible.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_no_feasible_design_has_its_own_exit_status_and_says_why(impossible, tmp_path, capsys):
    import re

    from explorer.cli.commands import main
    from explorer.core.errors import (
        EXIT_NO_FEASIBLE_DESIGN,
        EXIT_OK,
        EXIT_SIMULATIONS_FAILED,
        EXIT_USER_ERROR,
    )

    assert EXIT_NO_FEASIBLE_DESIGN not in (EXIT_OK, EXIT_USER_ERROR, EXIT_SIMULATIONS_FAILED)
    assert main(["run", str(impossible), "--out", str(tmp_path / "run")]) == EXIT_NO_FEASIBLE_DESIGN
    out = capsys.readouterr().out
    m = re.search(r"A_r0 must exceed ([0-9.]+) mm²", out)
    assert m and 0.062 <= float(m.group(1)) <= 0.064, out
    assert "completed with 0 failures" not in out
    report = (tmp_path / "run" / "report.html").read_text(encoding="utf-8")
    assert "No feasible design" in report and "A_r0 must exceed" in report
    assert "Ranked designs (top" not in report  # no ranking claimed
    assert main(["optimise", str(impossible), "--out", str(tmp_path / "opt")]) == EXIT_NO_FEASIBLE_DESIGN


@pytest.mark.slow
def test_run_summary_is_at_most_120_characters_wide(tmp_path, capsys):
    import re

    from explorer.cli.commands import main

    text = (ROOT / "studies" / "paper.toml").read_text(encoding="utf-8")
    text, n = re.subn(
        r"(?m)^A_r0 = \{[^}]*\}", 'A_r0 = { min = "0.05 mm^2", max = "0.4 mm^2", n = 15 }', text
    )
    assert n == 1
    study = tmp_path / "small.toml"
    study.write_text(text, encoding="utf-8")
    assert main(["run", str(study), "--out", str(tmp_path / "r"), "--no-confirm"]) == 0
    lines = capsys.readouterr().out.splitlines()
    wide = [
        ln
        for ln in lines
        if len(ln) > 120 and ln.split(":")[0] not in ("ranked", "study", "report", "pareto", "optimum")
    ]
    assert not wide, wide


def test_console_says_what_the_confirmed_designs_are():
    """ "confirmed the top 6 designs" when top_k was 5 and the 6th the study's reference design:
    the console names each kind."""
    from explorer.cli.cmd_run import confirmed_what

    assert (
        confirmed_what(["sweep"] * 5 + ["reference"])
        == "the top 5 designs and 1 reference design of the study"
    )
    assert confirmed_what(["sweep"] * 5 + ["optimiser", "reference", "reference"]) == (
        "the top 5 designs, the optimiser's optimum and 2 reference designs of the study"
    )
    assert confirmed_what(["sweep"]) == "the top 1 design"
    assert confirmed_what(["sweep", "sweep", "optimiser"]) == "the top 2 designs and the optimiser's optimum"


def test_study_scheduler_needs_confirmation(tmp_path, one_step_study_file):
    """Defect 17: a study file's scheduler is used only when the command line confirms it
    (``--scheduler from-study``); dask exchanges pickled code. Unconfirmed, the run stops before
    connecting anywhere; confirmed, it tries that address (a closed local port here)."""
    p = one_step_study_file('[execution]\nscheduler = "tcp://127.0.0.1:9"\n')
    res = run_explorer("run", p, "--out", tmp_path / "o1", "--no-confirm")
    one_line_user_error(res, "--scheduler from-study", "pickled")
    from explorer.pipeline import run_pipeline

    with pytest.raises(explorer.ExplorerError, match="from-study"):
        run_pipeline(explorer.load_study(p), tmp_path / "o2")
    # --backend loky on the command line: the study's scheduler is not used, no confirmation needed
    res = run_explorer("run", p, "--out", tmp_path / "o3", "--no-confirm", "--backend", "loky")
    assert res.returncode == 0, res.stderr[-2000:]
    from explorer.inputs.study.execution import resolve_scheduler

    assert resolve_scheduler("from-study", explorer.load_study(p).execution, str(p)) == "tcp://127.0.0.1:9"


@pytest.mark.parametrize(
    "make, fragment",
    [
        (lambda d: (d / "file").write_text("x") and d / "file", "is a file, not a directory"),
        (lambda d: (d / "file").write_text("x") and d / "file" / "sub", "a parent is a file"),
    ],
)
def test_run_out_paths(tmp_path, make, fragment, one_step_study_file):
    """Defect 8: ``run --out FILE`` was a NotADirectoryError traceback."""
    out = make(tmp_path)
    res = run_explorer("run", one_step_study_file(), "--out", out, "--no-confirm")
    one_line_user_error(res, "--out", fragment)


@pytest.mark.slow
def test_run_out_read_only(tmp_path, one_step_study_file):
    """Defect 8: a read-only ``--out`` was a PermissionError traceback (as root, permission bits
    do not bind: the directory is then a read-only mount point if unshare is available)."""
    ro = tmp_path / "ro"
    ro.mkdir()
    prefix = read_only_runner(ro) if os.geteuid() == 0 else []
    if os.geteuid() != 0:
        os.chmod(ro, 0o555)
    try:
        res = subprocess.run(
            [
                *prefix,
                sys.executable,
                "-m",
                "explorer.cli",
                "run",
                str(one_step_study_file()),
                "--out",
                str(ro),
                "--no-confirm",
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        one_line_user_error(res, "--out", str(ro))
    finally:
        os.chmod(ro, 0o755)


@pytest.mark.slow
def test_run_answers_when_no_A_r0_operates(tmp_path):
    """Defect 4 through ``explorer run`` (it hung the same way as the optimiser): the paper's
    study with ``damping = "10000 N*s/m"`` ends with exit status 4 and the diagnosis."""
    from helpers.fuzzing import time_limit

    p = tmp_path / "s.toml"
    p.write_text(PAPER.read_text().replace('damping = "10 N*s/m"', 'damping = "10000 N*s/m"'))
    with time_limit(180):
        res = run_explorer("run", p, "--out", tmp_path / "o")
    assert res.returncode == 4, (res.returncode, res.stderr[-2000:])
    assert "no feasible design" in res.stdout and "Traceback" not in res.stderr


def test_cli_scheduler_needs_dask(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "explorer.cli",
            "run",
            str(ROOT / "studies" / "paper.toml"),
            "--backend",
            "loky",
            "--scheduler",
            "tcp://127.0.0.1:1",
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 2 and "needs --backend dask" in r.stderr and not (tmp_path / "o").exists()


@pytest.mark.slow
def test_cli_reports_failures_in_exit_status(tmp_path, small_study_text):
    p = tmp_path / "small.toml"
    p.write_text(small_study_text + "[solver]\nmax_steps = 20\n")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "explorer.cli",
            "run",
            str(p),
            "--out",
            str(tmp_path / "o"),
            "--backend",
            "serial",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 3 and "completed with 4 failures" in r.stdout, r.stdout + r.stderr


LARGE = ROOT / "studies" / "large_spool.toml"


@pytest.mark.slow
def test_large_spool_says_no_design_meets_the_yield_with_its_own_exit_status(tmp_path):
    out = tmp_path / "o"
    r = subprocess.run(
        [sys.executable, "-m", "explorer.cli", "run", str(LARGE), "--out", str(out), "--no-confirm"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=600,
    )
    rec = json.loads((out / "recommendation.json").read_text())
    # under the default tolerances no design of the 8 mm / 280 bar study reaches its 99 % (the
    # best keeps about 28 %): the run says so, with its own exit status
    assert rec["meets_min_yield"] is False
    assert r.returncode == EXIT_YIELD_NOT_MET != 2, r.stderr[-2000:]
    assert "warning: No design of this study meets the yield of 99.0%" in r.stdout
    assert rec["worst_tolerance"]["parameter"] in PARAMETERS and rec["binding_constraint"]["constraint"]
    # the recommended (highest-yield) design's yield recomputed on the same samples one at a time
    # through the design core: below the target, as the run says
    study = explorer.load_study(LARGE)
    tol, st, b = study_tolerances(study), study.stage(), list(study.catalog)
    s = draw_samples(tol, st, b)
    best = rec["design"]
    i = [x.name for x in b].index(best["bender"])
    A, d, x0 = best["A_r0_mm2"] * 1e-6, best["d_mm"] * 1e-3, best["x0_mm"] * 1e-3
    ok, _, _ = design_core_samples(st, b, A, d, i, x0, s, tol.q_null_max, tol.fail_safe_factor)
    assert best["yield"] == pytest.approx(np.mean(ok), abs=1.5 / s.n) and np.mean(ok) < 0.99
    assert "Traceback" not in r.stderr
    html = (out / "report.html").read_text()
    assert html.index("Recommendation") < html.index("Summary")
