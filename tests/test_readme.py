"""The README's examples run as written (issue 15): every fenced ``sh`` block through bash and every
``python`` block, in order and in one namespace, in a scratch directory holding a copy of
``studies/`` (so relative paths resolve and outputs stay out of the repository).

A block is skipped when the line just before its opening fence is the marker
``<!-- readme-test: skip: REASON -->`` (an HTML comment, invisible when rendered): for an
installation, a cluster, or work of minutes. The README says so too. Its stated defaults
(``[ranking] top_k``, ...) are checked against the code.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
SKIP = re.compile(r"^<!--\s*readme-test:\s*skip\b.*-->\s*$")
FENCE = re.compile(r"^```(\w*)\s*$")


def readme_blocks(text: str) -> list[dict]:
    """Fenced blocks: language, code, first line number, and whether the skip marker precedes it."""
    lines = text.splitlines()
    blocks, i = [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if m and m.group(1):
            j = i + 1
            while j < len(lines) and not lines[j].startswith("```"):
                j += 1
            prev = next((lines[k] for k in range(i - 1, -1, -1) if lines[k].strip()), "")
            blocks.append(
                {
                    "lang": m.group(1),
                    "code": "\n".join(lines[i + 1 : j]),
                    "line": i + 1,
                    "skip": bool(SKIP.match(prev.strip())),
                }
            )
            i = j + 1
        else:
            i += 1
    return blocks


BLOCKS = readme_blocks(README.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    d = tmp_path_factory.mktemp("readme")
    shutil.copytree(ROOT / "studies", d / "studies")
    return d


def test_the_marker_and_the_parser():
    text = (
        "a\n<!-- readme-test: skip: slow -->\n```sh\nfalse\n```\n\n```python\nx = 1\n```\n```toml\n[a]\n```\n"
    )
    got = [(b["lang"], b["skip"], b["code"]) for b in readme_blocks(text)]
    assert got == [("sh", True, "false"), ("python", False, "x = 1"), ("toml", False, "[a]")]
    assert any(b["lang"] == "sh" and not b["skip"] for b in BLOCKS)
    assert any(b["lang"] == "python" and not b["skip"] for b in BLOCKS)


@pytest.mark.parametrize(
    "block",
    [b for b in BLOCKS if b["lang"] == "sh" and not b["skip"]],
    ids=lambda b: f"README.md:{b['line']}",
)
def test_readme_shell_block_runs(block, scratch):
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    proc = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", block["code"]],
        cwd=scratch,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, (
        f"README.md:{block['line']} exited {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    )


def test_readme_python_blocks_run_in_order(scratch, monkeypatch):
    monkeypatch.chdir(scratch)
    namespace: dict = {"__name__": "__readme__"}
    ran = 0
    for b in BLOCKS:
        if b["lang"] != "python" or b["skip"]:
            continue
        try:
            exec(compile(b["code"], f"README.md:{b['line']}", "exec"), namespace)
        except Exception as exc:
            pytest.fail(f"README.md:{b['line']}: {type(exc).__name__}: {exc}")
        ran += 1
    assert ran >= 1


def test_readme_states_the_true_defaults():
    """Issue 15 item 11: the defaults the README's study-file summary states are the code's."""
    import explorer

    text = README.read_text(encoding="utf-8")
    s = explorer.default_study()
    m = re.search(r"^\[ranking\]\s*#\s*top_k = (\d+).*keep = (\d+)", text, re.M)
    assert m, "the README's [ranking] line"
    assert (int(m.group(1)), int(m.group(2))) == (s.ranking.top_k, s.ranking.keep)
    m = re.search(r"^\[execution\].*jobs = (\d+).*min_parallel = (\d+)", text, re.M)
    assert m and (int(m.group(1)), int(m.group(2))) == (s.execution.jobs, s.execution.min_parallel)
    m = re.search(r"^\[constraints\].*fail_safe_factor = ([0-9.]+)", text, re.M)
    assert m and float(m.group(1)) == s.constraints.fail_safe_factor
