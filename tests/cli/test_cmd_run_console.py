"""``explorer run``'s console lines are at most 120 characters (a path longer than the line is
the one word that may not wrap), with the confirmation and the recommendation printed."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow  # a coarse paper study with two confirmed designs through the full model
def test_run_console_lines_fit_120_characters_with_a_confirmation(tmp_path, capsys):
    from explorer.cli.commands import main

    text = (ROOT / "studies" / "paper.toml").read_text(encoding="utf-8")
    text = re.sub(r"(?m)^A_r0 = \{[^}]*\}", 'A_r0 = { min = "0.05 mm^2", max = "0.4 mm^2", n = 15 }', text)
    text = re.sub(r"(?m)^d = \{[^}]*\}", 'd = { min = "0.4 mm", max = "1.6 mm", n = 13 }', text)
    text = re.sub(r"(?m)^top_k = 5", "top_k = 2", text)
    text, n = re.subn(r"(?m)^budget = \d+", "budget = 600", text)  # a short search: the lines are the point
    assert n == 1
    study = tmp_path / "a_study_with_a_rather_long_name_to_make_the_first_line_wide.toml"
    study.write_text(text, encoding="utf-8")
    main(["run", str(study), "--out", str(tmp_path / "r"), "--jobs", "1"])
    out = capsys.readouterr().out
    assert "recommendation" in out and "confirmed" in out
    wide = [ln for ln in out.splitlines() if len(ln) > 120 and not any(len(w) > 100 for w in ln.split())]
    assert not wide, wide
