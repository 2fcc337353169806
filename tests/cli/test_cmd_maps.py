"""``explorer maps`` end to end: a self-contained page, PNGs of every figure, bad output paths."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from helpers.cli import one_line_user_error, run_explorer
from helpers.paths import ROOT

pytest.importorskip("plotly")


def test_cli_maps_writes_self_contained_page(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "explorer.cli",
            "maps",
            str(ROOT / "studies" / "paper.toml"),
            "--out",
            str(tmp_path / "m"),
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    page = (tmp_path / "m" / "maps.html").read_text()
    # every figure (5 paper maps, the feasibility map, the Pareto plot) packed, drawn by the page's loader
    assert "<script src=" not in page and page.count('class="explorer-figure"') == 7


@pytest.mark.slow
@pytest.mark.browser  # headless Chromium
def test_cli_maps_png_export(tmp_path):
    """Static PNGs through kaleido (a test extra; it drives the Chromium the browser tests use)."""
    pytest.importorskip("kaleido", reason="kaleido is optional: pip install kaleido")
    import shutil

    if shutil.which("chromium") is None and not os.environ.get("CI"):
        pytest.skip("needs Chromium: apt-get install -y chromium")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "explorer.cli",
            "maps",
            str(ROOT / "studies" / "paper.toml"),
            "--out",
            str(tmp_path / "m"),
            "--png",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    pngs = sorted((tmp_path / "m" / "png").glob("*.png"))
    # every figure of the report the maps command draws (issue 15): 5 maps, feasibility, Pareto
    assert len(pngs) == 7 and all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    assert "Traceback" not in r.stderr


# ---- items 2, 3: the command line takes quantities; simulate --sine takes the study's amplitude --

PAPER = str(ROOT / "studies" / "paper.toml")


# ---- item 9: explorer maps --png writes every figure, mode 0644 -----------------------------------


@pytest.mark.browser  # headless Chromium
@pytest.mark.slow  # kaleido starts Chromium and exports seven figures (~30 s)
def test_maps_png_writes_every_figure_of_the_report_mode_0644(tmp_path, capsys):
    pytest.importorskip("kaleido", reason="kaleido is optional: pip install kaleido")
    import os
    import stat

    from explorer.cli.commands import main
    from explorer.inputs.study import load_study
    from explorer.plots.report_page import _slug, map_figures

    old = os.umask(0o022)
    try:
        rc = main(["maps", PAPER, "--out", str(tmp_path), "--png"])
    finally:
        os.umask(old)
    if rc == 2 and "kaleido" in capsys.readouterr().err:
        pytest.skip("kaleido present but cannot export here")
    assert rc == 0
    study = load_study(PAPER)
    names = list(map_figures(study, explorer_result(study)))
    assert "Feasibility map" in names and "Pareto plot" in names and len(names) == 7
    for name in names:
        png = tmp_path / "png" / f"{_slug(name)}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert stat.S_IMODE(png.stat().st_mode) == 0o644, (name, oct(png.stat().st_mode))


def explorer_result(study):
    from explorer.api import run_study

    return run_study(study)


@pytest.mark.parametrize(
    "make, fragment",
    [
        (lambda d: (d / "file").write_text("x") and d / "file", "is a file, not a directory"),
        (lambda d: (d / "file").write_text("x") and d / "file" / "sub", "a parent is a file"),
    ],
)
def test_maps_out_paths(tmp_path, make, fragment, one_step_study_file):
    """``maps --out FILE`` (or a path under a file) was a FileExistsError / NotADirectoryError
    traceback with exit 1; now the one-line user error of run/optimise/datasheet, exit 2,
    before the sweep runs."""
    out = make(tmp_path)
    res = run_explorer("maps", one_step_study_file(), "--out", out)
    one_line_user_error(res, "--out", fragment)
