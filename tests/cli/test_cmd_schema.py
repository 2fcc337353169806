"""``explorer schema`` prints the study schema."""

from __future__ import annotations

import json
import subprocess
import sys

from helpers.paths import ROOT

from explorer.inputs.study import study_schema


def test_explorer_schema_prints_the_schema():
    r = subprocess.run(
        [sys.executable, "-m", "explorer.cli", "schema"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == study_schema()
