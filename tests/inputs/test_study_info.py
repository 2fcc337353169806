"""Section [study] (explorer.inputs.study.info): a study name is a short directory name."""

from __future__ import annotations

import json

import pytest

import explorer
from explorer.core.errors import StudyError


@pytest.mark.parametrize(
    "name, fragment",
    [
        ("paper\n", "'paper\\n'"),  # was accepted: results/paper⏎
        ("x" * 300, "300 characters"),  # was an OSError traceback
        ("../up", "directory name"),
        (".hidden", "directory name"),
        ("a/b", "directory name"),
    ],
)
def test_study_names(tmp_path, name, fragment):
    """Defect 7: a study name is a short directory name; a trailing newline is not one."""
    p = tmp_path / "s.toml"
    p.write_text(f"[study]\nname = {json.dumps(name)}\n")
    with pytest.raises(StudyError) as exc:
        explorer.load_study(p)
    msg = str(exc.value)
    assert "[study].name" in msg and fragment in msg and "\n" not in msg, msg
