"""The tests' own layout: ``tests/<layer>/test_<module>[_<topic>].py``, the layer folders mirroring
``explorer/``, each file named after a module of its layer; no test file at ``tests/`` top level
but the README's (and conftest.py)."""

from __future__ import annotations

from pathlib import Path

from helpers.paths import ROOT

TESTS = ROOT / "tests"
PACKAGE = ROOT / "explorer"
#: test folders that mirror no layer of explorer/: the Python API (explorer/api.py) and the
#: package as a whole (its layers contract, its start-up, this layout, the wheel's package list)
SPECIAL = {"api": {"api"}, "package": {"layers", "tests_layout", "packaging"}}
#: the only test file at tests/ top level: the README's examples (owned by the docs)
TOP_LEVEL = {"test_readme.py"}


def module_names(layer: Path) -> set[str]:
    """The names a test file of ``layer`` may be named after: every module and package under it,
    also prefixed by its package below the layer (``study_requirements`` for
    ``inputs/study/requirements.py``)."""
    names = set()
    for p in layer.rglob("*.py"):
        parts = list(p.relative_to(layer).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if not parts:
            continue
        names.add(parts[-1].lstrip("_"))
        names.add("_".join(x.lstrip("_") for x in parts))
    return names


def misplaced(tests: Path, package: Path) -> list[str]:
    """Test files that sit at the top level or are not named after a module of their folder's
    layer (``test_<module>.py`` or ``test_<module>_<topic>.py``)."""
    bad = [p.name for p in tests.glob("test_*.py") if p.name not in TOP_LEVEL]
    for folder in sorted(
        p for p in tests.iterdir() if p.is_dir() and p.name not in ("helpers", "__pycache__")
    ):
        layer = package / folder.name
        if folder.name in SPECIAL:
            names = SPECIAL[folder.name]
        elif layer.is_dir():
            names = module_names(layer)
        else:
            bad += [str(p.relative_to(tests)) for p in folder.rglob("test_*.py")]
            continue
        for p in folder.rglob("test_*.py"):
            sub = p.parent.relative_to(folder).parts  # tests/physics/transient/ for physics/transient/
            allowed = module_names(layer.joinpath(*sub)) if sub else names
            stem = p.stem[len("test_") :]
            if not any(stem == n or stem.startswith(n + "_") for n in allowed):
                bad.append(str(p.relative_to(tests)))
    return sorted(bad)


def test_every_test_file_sits_in_its_layer_and_is_named_after_a_module():
    assert misplaced(TESTS, PACKAGE) == []


def test_layer_folders_mirror_the_package():
    """Each folder of tests/ is a layer of explorer/ (or api, package); a layer with tests has
    them there, not elsewhere."""
    layers = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}
    folders = {p.name for p in TESTS.iterdir() if p.is_dir() and p.name not in ("helpers", "__pycache__")}
    assert folders - layers - set(SPECIAL) == set()
    assert not [p for p in TESTS.glob("*/__init__.py") if p.parent.name != "helpers"], "no __init__.py"


def test_the_layout_check_can_fail(tmp_path):
    """misplaced() on a hand-made tree: a top-level test, a test in the wrong layer, a folder that is
    no layer, and the good cases (module, module with topic, sub-package prefix, sub-folder)."""
    pkg, tests = tmp_path / "explorer", tmp_path / "tests"
    for f in ("core/units.py", "inputs/study/requirements.py", "physics/transient/model.py", "api.py"):
        (pkg / f).parent.mkdir(parents=True, exist_ok=True)
        (pkg / f).write_text("")
    for d in ("core", "inputs", "inputs/study", "physics", "physics/transient"):
        (pkg / d / "__init__.py").write_text("")
    good = [
        "test_readme.py",
        "core/test_units.py",
        "core/test_units_grammar.py",
        "inputs/test_study_requirements.py",
        "inputs/test_requirements.py",
        "physics/transient/test_model.py",
        "api/test_api.py",
    ]
    bad = [
        "test_everyday.py",
        "core/test_model.py",
        "nowhere/test_units.py",
        "physics/transient/test_units.py",
    ]
    for f in good + bad:
        (tests / f).parent.mkdir(parents=True, exist_ok=True)
        (tests / f).write_text("")
    assert misplaced(tests, pkg) == sorted(
        ["test_everyday.py", "core/test_model.py", "nowhere/test_units.py", "physics/transient/test_units.py"]
    )
