"""The progress bars of a run (explorer.pipeline.progress): one for the simulations, the tuning,
the bands and the datasheet, on stderr; nothing of them when stderr is not a terminal."""

from __future__ import annotations

import re

import pytest
from helpers.study_files import SMALL_AUTO

import explorer
from explorer.pipeline.progress import Progress, bars_wanted

#: the tuning study of the pipeline tests, confirmed once (no search): one bar of each kind
SMALL = SMALL_AUTO + "[search]\nenabled = false\n"


def test_a_bar_counts_to_its_total_and_is_silent_when_off(capsys):
    with Progress(5, True, label="tuning", unit="design") as bar:
        for _ in range(5):
            bar.step()
    err = capsys.readouterr().err
    assert re.search(r"tuning:\s+0%\|.*\| 0/5 ", err) and bar.done == 5  # redrawn at most 4 times a second
    with Progress(5, False, label="tuning") as bar:
        bar.step(5)
    assert capsys.readouterr().err == "" and bar.done == 5


def test_bars_only_on_a_terminal(monkeypatch):
    assert bars_wanted(True) and not bars_wanted(False)
    monkeypatch.delenv("CI", raising=False)
    monkeypatch.setattr("sys.stderr.isatty", lambda: False, raising=False)
    assert not bars_wanted(None)


@pytest.mark.slow
def test_a_run_draws_a_bar_for_the_tuning_the_simulations_and_the_bands(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(SMALL)
    study = explorer.load_study(p)
    explorer.run_pipeline(study, tmp_path / "on", backend="serial", report=False, progress=True)
    err = capsys.readouterr().err
    for label in ("tuning", "simulations", "bands"):
        assert re.search(rf"{label}:\s+\d+%", err), (label, err[-2000:])
    explorer.run_pipeline(study, tmp_path / "off", backend="serial", report=False, progress=False)
    assert "%|" not in capsys.readouterr().err
