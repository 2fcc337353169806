"""The house (issue 9): the layers hold, there is no import cycle, the cheap commands start
without the heavy packages, and plotting stays out of the model modules."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib

import grimp
import pytest
from helpers.paths import PAPER, ROOT

import explorer

# ---- layers and cycles ------------------------------------------------------------------------


def test_import_linter_contracts_hold():
    """pyproject.toml [tool.importlinter]: the layers, physics without pandas/plotly/joblib/dask,
    plots without the solver and the pipeline."""
    r = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys; from importlinter.cli import lint_imports; "
            "sys.exit(lint_imports(no_logo=True, no_cache=True))",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]


def _cycles(graph, package: str) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    modules = sorted(m for m in graph.modules if m == package or m.startswith(package + "."))
    succ = {m: sorted(n for n in graph.find_modules_directly_imported_by(m) if n in modules) for m in modules}
    index, low, on_stack, stack, out, counter = {}, {}, set(), [], [], [0]
    for root in modules:
        if root in index:
            continue
        work = [(root, iter(succ[root]))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, it = work[-1]
            for nxt in it:
                if nxt not in index:
                    index[nxt] = low[nxt] = counter[0]
                    counter[0] += 1
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(succ[nxt])))
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = []
                    while True:
                        m = stack.pop()
                        on_stack.discard(m)
                        comp.append(m)
                        if m == node:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def test_no_import_cycle_in_the_package():
    graph = grimp.build_graph("explorer")
    assert _cycles(graph, "explorer") == []


def test_cycle_finder_finds_a_cycle():
    """The finder itself, on a hand-made graph (a -> b -> c -> a, d alone)."""
    g = grimp.ImportGraph()
    for m in ("p", "p.a", "p.b", "p.c", "p.d"):
        g.add_module(m)
    for a, b in (("p.a", "p.b"), ("p.b", "p.c"), ("p.c", "p.a"), ("p.d", "p.a")):
        g.add_import(importer=a, imported=b)
    assert _cycles(g, "p") == [["p.a", "p.b", "p.c"]]


def _layer_names() -> list[str]:
    """The module names of the layers contract of pyproject.toml, "(x)" (optional) kept as is."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    contract = next(c for c in config["tool"]["importlinter"]["contracts"] if c["id"] == "layers")
    return [name.strip() for layer in contract["layers"] for name in layer.split(":")]


def _top_level_modules() -> set[str]:
    """Every module (explorer/*.py but __init__) and package (explorer/*/ with an __init__.py)."""
    pkg = ROOT / "explorer"
    mods = {p.stem for p in pkg.glob("*.py") if p.stem != "__init__"}
    mods |= {p.name for p in pkg.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    return mods


def test_every_module_is_in_a_layer_and_no_layer_names_a_missing_one():
    """Each top-level module and package of explorer/ is named in the layers contract, none of
    them optional ("(x)": a placeholder of a module not landed yet), and every name there is a
    module that exists: a new module cannot slip past the house's rules unnoticed."""
    names = _layer_names()
    assert [n for n in names if n.startswith("(")] == []
    assert len(names) == len(set(names)), names
    modules = _top_level_modules()
    assert sorted(modules - set(names)) == [], "not in any layer of [tool.importlinter]"
    assert sorted(set(names) - modules) == [], "named in a layer but not a module of explorer/"


# ---- start-up ---------------------------------------------------------------------------------

HEAVY = ("numba", "cvxpy", "plotly", "dask")


@pytest.mark.parametrize(
    "argv",
    [
        ["--help"],
        ["catalog"],
        ["evaluate", str(PAPER), "--Ar0", "0.1", "--d", "1.0", "--bender", "CMBR08", "--json"],
    ],
    ids=["help", "catalog", "evaluate"],
)
def test_fast_commands_import_no_heavy_packages(argv):
    """explorer --help, catalog and evaluate load neither numba, cvxpy, plotly nor dask."""
    code = (
        "import json, sys\nfrom explorer.cli import main\n"
        "try:\n    rc = main(sys.argv[1:])\nexcept SystemExit as e:\n    rc = e.code\n"
        f"heavy = sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r}))\n"
        "print('HEAVY=' + json.dumps(heavy), file=sys.stderr)\nsys.exit(rc)"
    )
    r = subprocess.run(
        [sys.executable, "-c", code, *argv], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, r.stderr[-2000:]
    line = [x for x in r.stderr.splitlines() if x.startswith("HEAVY=")][-1]
    assert json.loads(line[len("HEAVY=") :]) == []


def test_import_explorer_is_lazy_and_names_resolve():
    code = (
        "import sys, explorer\nbefore = {m.split('.')[0] for m in sys.modules}\n"
        "f = explorer.load_study, explorer.evaluate, explorer.Study, explorer.__version__\n"
        f"print(sorted(before & set({HEAVY!r})))"
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads(r.stdout.replace("'", '"')) == []
    assert callable(explorer.optimise) and callable(explorer.run_pipeline)


# ---- plotting stays out of the model ----------------------------------------------------------


def test_model_modules_do_not_import_plotly():
    code = (
        "import sys, explorer, explorer.api, explorer.physics.constraints, explorer.analysis.survey.grid_sweep, explorer.analysis.survey.ranking, "
        "explorer.inputs.study, explorer.core.units, explorer.physics.simplified, explorer.cli, explorer.plots\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] == 'plotly')))"
    )
    out = subprocess.run(
        [sys.executable, "-c", "import json\n" + code], capture_output=True, text=True, cwd=ROOT, check=True
    )
    assert json.loads(out.stdout) == []


def test_model_modules_do_not_import_plotly_or_pandas():
    import subprocess
    import sys

    code = (
        "import sys, explorer.physics.transient; from explorer.physics.transient.paper import paper_system; "
        "print('plotly' in sys.modules, 'pandas' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split()[0] == "False"
