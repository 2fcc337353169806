"""The examples of README.md and of every docs/*.md run as written: every fenced ``sh`` block
through bash and every ``python`` block, a file's in order and in one namespace, in a scratch
directory holding a copy of ``studies/`` (so relative paths resolve and outputs stay out of the
repository).

The line just before a block's opening fence may be one of these markers (HTML comments,
invisible when rendered):

* ``<!-- readme-test: skip: REASON -->``: never run (an installation, a cluster, work of minutes);
* ``<!-- readme-test: slow: REASON -->``: run only in the full set (``-m "slow or not slow"``).

Also checked here, without running anything heavy: the README's size and links, that the
docs quote no history or outside file, the defaults docs/studies.md states, and that every
number marked ``<!-- num:NAME -->`` in the docs is one docs/build_numbers.py makes, holding the
value it measured (docs/numbers.json).
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
MARKER = re.compile(r"^<!--\s*readme-test:\s*(skip|slow)\b.*-->\s*$")
FENCE = re.compile(r"^```(\w*)\s*$")


def doc_files() -> list[Path]:
    return [README, *sorted(DOCS.glob("*.md"))]


def readme_blocks(text: str) -> list[dict]:
    """Fenced blocks: language, code, first line number, and the marker before it (skip, slow)."""
    lines = text.splitlines()
    blocks, i = [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if m and m.group(1):
            j = i + 1
            while j < len(lines) and not lines[j].startswith("```"):
                j += 1
            prev = next((lines[k] for k in range(i - 1, -1, -1) if lines[k].strip()), "")
            mark = MARKER.match(prev.strip())
            kind = mark.group(1) if mark else None
            blocks.append(
                {
                    "lang": m.group(1),
                    "code": "\n".join(lines[i + 1 : j]),
                    "line": i + 1,
                    "skip": kind == "skip",
                    "slow": kind == "slow",
                }
            )
            i = j + 1
        elif lines[i].startswith("```"):  # an unlabelled block: skip past its closing fence
            j = i + 1
            while j < len(lines) and not lines[j].startswith("```"):
                j += 1
            i = j + 1
        else:
            i += 1
    return blocks


def _rel(path: Path) -> str:
    return str(path.relative_to(ROOT))


BLOCKS = {_rel(p): readme_blocks(p.read_text(encoding="utf-8")) for p in doc_files()}


def _params(lang):
    out = []
    for name, blocks in BLOCKS.items():
        for b in blocks:
            if b["lang"] == lang and not b["skip"]:
                marks = [pytest.mark.slow] if b["slow"] else []
                out.append(pytest.param(name, b, marks=marks, id=f"{name}:{b['line']}"))
    return out


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    d = tmp_path_factory.mktemp("readme")
    shutil.copytree(ROOT / "studies", d / "studies")
    return d


def test_the_markers_and_the_parser():
    text = (
        "a\n<!-- readme-test: skip: slow -->\n```sh\nfalse\n```\n\n```python\nx = 1\n```\n"
        "<!-- readme-test: slow: minutes -->\n```toml\n[a]\n```\n```\nplain\n```\n"
    )
    got = [(b["lang"], b["skip"], b["slow"], b["code"]) for b in readme_blocks(text)]
    assert got == [
        ("sh", True, False, "false"),
        ("python", False, False, "x = 1"),
        ("toml", False, True, "[a]"),
    ]
    every = [b for blocks in BLOCKS.values() for b in blocks]
    assert any(b["lang"] == "sh" and not b["skip"] and not b["slow"] for b in BLOCKS["README.md"])
    assert any(b["lang"] == "python" and not b["skip"] and not b["slow"] for b in every)
    assert len(BLOCKS) >= 10, "README.md and the reference in docs/"


@pytest.mark.parametrize("name, block", _params("sh"))
def test_shell_block_runs(name, block, scratch):
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    proc = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", block["code"]],
        cwd=scratch,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, (
        f"{name}:{block['line']} exited {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    )


def _run_python_blocks(name, scratch, monkeypatch, *, with_slow):
    monkeypatch.chdir(scratch)
    namespace: dict = {"__name__": "__readme__"}
    ran = 0
    for b in BLOCKS[name]:
        if b["lang"] != "python" or b["skip"] or (b["slow"] and not with_slow):
            continue
        try:
            exec(compile(b["code"], f"{name}:{b['line']}", "exec"), namespace)
        except Exception as exc:
            pytest.fail(f"{name}:{b['line']}: {type(exc).__name__}: {exc}")
        ran += 1
    return ran


_PY = [
    n
    for n, bl in BLOCKS.items()
    if any(b["lang"] == "python" and not b["skip"] and not b["slow"] for b in bl)
]
_PY_SLOW = [n for n, bl in BLOCKS.items() if any(b["lang"] == "python" and b["slow"] for b in bl)]


@pytest.mark.parametrize("name", _PY)
def test_python_blocks_run_in_order(name, scratch, monkeypatch):
    assert _run_python_blocks(name, scratch, monkeypatch, with_slow=False) >= 1


if _PY_SLOW:  # only where a file has a slow Python block (pytest would report an empty set as a skip)

    @pytest.mark.slow
    @pytest.mark.parametrize("name", _PY_SLOW)
    def test_python_blocks_run_in_order_with_the_slow_ones(name, scratch, monkeypatch):
        assert _run_python_blocks(name, scratch, monkeypatch, with_slow=True) >= 1


@pytest.mark.parametrize("name, block", _params("toml"))
def test_toml_block_is_a_valid_study_fragment(name, block):
    """A study-file example loads: its sections over the paper study, checked as a file is."""
    import tomllib

    from explorer.inputs.study import study_from_dict

    fragment = tomllib.loads(block["code"])
    study = tomllib.loads((ROOT / "studies" / "paper.toml").read_text(encoding="utf-8"))
    study.update(fragment)
    study_from_dict(study)


def test_docs_state_the_true_defaults():
    """The defaults the study-file summary (docs/studies.md) states are the code's."""
    import explorer

    text = (DOCS / "studies.md").read_text(encoding="utf-8")
    s = explorer.default_study()
    m = re.search(r"^\[ranking\]\s*#\s*top_k = (\d+).*keep = (\d+)", text, re.M)
    assert m, "the [ranking] line of docs/studies.md"
    assert (int(m.group(1)), int(m.group(2))) == (s.ranking.top_k, s.ranking.keep)
    m = re.search(r"^\[execution\].*jobs = (\d+).*min_parallel = (\d+)", text, re.M)
    assert m and (int(m.group(1)), int(m.group(2))) == (s.execution.jobs, s.execution.min_parallel)
    m = re.search(r"^\[constraints\].*fail_safe_factor = ([0-9.]+)", text, re.M)
    assert m and float(m.group(1)) == s.constraints.fail_safe_factor


def test_the_readme_is_a_front_door():
    text = README.read_text(encoding="utf-8")
    assert len(text.encode("utf-8")) <= 12 * 1024, "README.md at most 12 KB: the reference goes to docs/"
    # the two commands CI runs (.ci/run), byte for byte
    assert (
        'python3 -m venv .venv && . .venv/bin/activate && pip install -q ".[test]" && '
        "explorer run studies/paper.toml" in text
    )
    assert ". .venv/bin/activate && python -m pytest" in text
    for name in (
        "outputs",
        "robust",
        "control",
        "datasheet",
        "calibration",
        "model",
        "architecture",
        "benchmarks",
    ):
        assert f"docs/{name}.md" in text, f"the README links docs/{name}.md"


_LINK = re.compile(r"\]\(([^)\s#]+)(#[^)\s]*)?\)")


_LINK_ANCHOR = re.compile(r"\]\(([^)\s#]*)#([^)\s]+)\)")


def anchors(text: str) -> set[str]:
    """The anchors GitHub gives the headings of a markdown text (outside fenced blocks)."""
    out, fenced = set(), False
    for line in text.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and (m := re.match(r"^#{1,6}\s+(.*)$", line)):
            slug = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower()).replace(" ", "-")
            out.add(slug)
    return out


def test_the_anchors():
    assert anchors("# The paper study's answer\n```\n# not a heading\n```\n## Metrics: definitions") == {
        "the-paper-studys-answer",
        "metrics-definitions",
    }


@pytest.mark.parametrize("path", doc_files(), ids=_rel)
def test_links_resolve(path):
    """Every relative link of the README and the docs names a file of the repository, and a
    heading of it where it names one."""
    text = path.read_text(encoding="utf-8")
    missing = [
        target
        for target, _ in _LINK.findall(text)
        if "://" not in target and not target.startswith("mailto:") and not (path.parent / target).exists()
    ]
    assert not missing, f"{_rel(path)} links to missing files: {missing}"
    for target, anchor in _LINK_ANCHOR.findall(text):
        if "://" in target:
            continue
        doc = path.parent / target if target else path
        assert anchor in anchors(doc.read_text(encoding="utf-8")), (
            f"{_rel(path)}: no heading #{anchor} in {doc.name}"
        )


@pytest.mark.parametrize("path", doc_files(), ids=_rel)
def test_no_history_and_no_outside_file(path):
    text = path.read_text(encoding="utf-8")
    assert not re.search(r"\bissue \d", text, re.I), "history belongs in git"
    for outside in ("../shared", "MODEL.md", "STYLE.md", "/work/"):
        assert outside not in text, f"{_rel(path)} names {outside}"


def _build_numbers():
    spec = importlib.util.spec_from_file_location("build_numbers", DOCS / "build_numbers.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_span_parser():
    bn = _build_numbers()
    text = "a <!-- num:x -->1.5<!-- /num --> b <!-- num:y -->\n```text\nz\n```\n<!-- /num --> c"
    assert bn.spans(text) == [("x", "1.5"), ("y", "\n```text\nz\n```\n")]
    assert bn.fill(text, {"x": "2"}).startswith("a <!-- num:x -->2<!-- /num --> b")
    assert bn.check({}) or not any(bn.spans(p.read_text()) for p in bn.doc_files())


def test_every_quoted_number_is_measured():
    """Every marked number names one the script makes and holds the value it measured; no
    measured number is left over from a name the script no longer makes."""
    bn = _build_numbers()
    store = json.loads((DOCS / "numbers.json").read_text(encoding="utf-8"))
    assert not bn.check(store), "\n".join(bn.check(store))
    assert set(store) <= set(bn.KNOWN), sorted(set(store) - set(bn.KNOWN))
    assert all(store[k]["group"] == bn.KNOWN[k] for k in store)
    used = {name for p in doc_files() for name, _ in bn.spans(p.read_text(encoding="utf-8"))}
    assert {"paper_console", "rec_yield_pct", "paper_run_s"} <= used, "the paper study's answer is measured"


def test_outputs_names_every_column_family():
    """docs/outputs.md names every column family of ranked.csv and confirmed.csv the paper study
    writes (as the script last measured it: docs/numbers.json)."""
    store = json.loads((DOCS / "numbers.json").read_text(encoding="utf-8"))
    text = (DOCS / "outputs.md").read_text(encoding="utf-8")
    families = json.loads(store["column_families"]["value"])
    missing = [f for f in families if f"`{f}`" not in text]
    assert not missing, f"docs/outputs.md does not name: {missing}"


def test_model_account_holds_what_the_code_cites():
    """Where code and tests cite docs/model.md for a section by name, that section exists."""
    text = (DOCS / "model.md").read_text(encoding="utf-8")
    cited = set()
    for path in [*ROOT.joinpath("explorer").rglob("*.py"), *ROOT.joinpath("tests").rglob("*.py")]:
        src = path.read_text(encoding="utf-8")
        cited |= set(re.findall(r'docs/model\.md[,:]?\s*(?:\(|,)?\s*"([^"]+)"', src))
        if "docs/model.md Section 3" in src:
            cited.add("Section 3")
    for c in cited:
        head = " ".join(c.split())
        assert head in " ".join(text.split()), f"docs/model.md lacks {c!r}"
    # the statements the code and the tests cite docs/model.md for, without a section name
    for statement in (
        "only make sense with the error in mm",  # explorer/physics/transient/model_params.py
        "a few hundredths of a L/min at null, per valve",
        "come close to the simplified model's x_max and v_max",
        "Table 3 follows only from the unrounded A_s",
        "not Table 3's 0.05793 mm",
        "near 0.175 mm² (the paper says 0.15)",
        "reach zero near 0.062–0.064 mm²",
        "above about 1.54 mm",
        "about 1.15",
        "CMBR03 has too little stroke for every d and A_r0",
        "there is no real operating point",
        "Q_max, eq (5) [L/min] | 65.8",
    ):
        assert statement in " ".join(text.split()), f"docs/model.md lacks {statement!r}"
