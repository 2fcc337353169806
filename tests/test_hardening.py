"""Hardening (issue 16): every defect of the adversarial reliability run, reproduced.

Each test names the defect it reproduces (``defect N``, numbered as in the issue). A defect
is fixed when the input gives one clear line (file, field, value, what is allowed) and a
user-error exit, or works correctly: never a traceback, a hang or a silent wrong answer.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import shutil
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

import explorer
from explorer.core.errors import CatalogError, StudyError, UnitError
from explorer.core.units import parse_quantity
from explorer.pipeline import memo

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "studies" / "paper.toml"
CATALOG_HEADER = "model,L_max_um,F_b_max_N,k_rb_N_per_um\n"


# --- defect 1: unit expressions -------------------------------------------------------------


@pytest.mark.parametrize(
    "text, si, fragment",
    [
        ("7 mm / 0", "m", "'0' where a unit name was expected"),  # was ZeroDivisionError
        ("(7 mm", "m", "expected a number and a unit"),  # was tokenize.TokenError
        ("7 (mm", "m", "without its ')'"),
        ("10**400 mm", "m", "where a unit name was expected"),  # was OverflowError
        ("9**9**9 g", "kg", "where a unit name was expected"),  # hung past 60 s
        ("7 mm^2^3", "m^6", "a power of a power"),
        ("7 mm^99", "m", "power 99 (at most 9)"),
        ("7 ((((mm))))", "m", "nested parentheses"),
        ("1e400 mm", "m", "must be finite"),
        ("nan mm", "m", "must be finite"),
        ("-inf bar", "Pa", "must be finite"),
        ("1e300 km^3", "m^3", "must be finite"),  # finite number, infinite SI value
        ("7 furlongs_of_x", "m", "unknown unit"),
        ("7 mm.real", "m", "'.' in the unit"),
        ("7 __import__('os')", "m", "where a unit name was expected"),
        ("x" * 500, "m", "at most 100 characters"),
    ],
)
def test_unit_strings_outside_the_grammar_are_unit_errors(text, si, fragment):
    """Defect 1: pint's own exceptions (ZeroDivisionError, TokenError, OverflowError) and the
    exponent tower that hung become one UnitError naming the field, the value and the grammar."""
    with pytest.raises(UnitError) as exc:
        parse_quantity(text, si, "s.toml [main_stage].mass")
    msg = str(exc.value)
    assert msg.startswith("s.toml [main_stage].mass: ") and fragment in msg, msg
    assert len(msg) < 400 and "\n" not in msg


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf"), 10**400])
def test_non_finite_numbers_must_be_finite(value):
    """Defect 1/15: nan, inf and a float overflow say "must be finite"."""
    with pytest.raises(UnitError, match="must be finite"):
        parse_quantity(value, "", "[oil].air_fraction")


@pytest.mark.parametrize(
    "text, si, expected",
    [
        ("7 mm", "m", 7e-3),
        ("7mm", "m", 7e-3),
        ("0.34 N/um", "N/m", 0.34e6),
        ("450 V/(mm*s)", "V/(m*s)", 450e3),
        ("7500 1/s", "1/s", 7500.0),
        ("10 N s/m", "N*s/m", 10.0),
        ("1.2 L/min", "m^3/s", 1.2e-3 / 60),
        ("3 µm", "m", 3e-6),
        ("3 μm", "m", 3e-6),
        ("0.1 mm**2", "m^2", 1e-7),
        ("1e-06 m^2", "m^2", 1e-6),
        ("851 kg/m^3", "kg/m^3", 851.0),
        ("50 %", "", 0.5),
        ("0.7", "", 0.7),
        ("2 m^-1", "1/m", 2.0),
        ("-1 um", "m", -1e-6),
    ],
)
def test_the_grammar_reads_every_unit_the_tool_uses(text, si, expected):
    """The bounded grammar still reads the units of the studies, the README and the resolved
    study.json (independent values: SI by hand)."""
    assert parse_quantity(text, si) == pytest.approx(expected, rel=1e-12)


def test_unit_error_in_a_study_names_file_and_field(tmp_path):
    """Defect 1 through the loader: the study file and the field are named."""
    p = tmp_path / "s.toml"
    p.write_text('[main_stage]\nspool_diameter = "7 mm / 0"\n')
    with pytest.raises(UnitError) as exc:
        explorer.load_study(p)
    assert str(p) in str(exc.value) and "spool_diameter" in str(exc.value)


def test_exponent_tower_does_not_hang(tmp_path):
    """Defect 1: ``mass = "9**9**9 g"`` is refused at once (it hung past 60 s): in a subprocess
    with a hard time limit so a regression cannot hang the suite."""
    p = tmp_path / "s.toml"
    p.write_text('[main_stage]\nmass = "9**9**9 g"\n')
    code = (
        "import sys, explorer\n"
        "try:\n    explorer.load_study(sys.argv[1])\n"
        "except explorer.UnitError as e:\n    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code, str(p)], capture_output=True, text=True, timeout=60)
    assert "[main_stage].mass" in out.stdout and out.returncode == 0, out.stderr


# --- defects 12, 15: catalogs ---------------------------------------------------------------


def _catalog_error(path) -> str:
    with pytest.raises(CatalogError) as exc:
        explorer.load_catalog(path)
    msg = str(exc.value)
    assert "\n" not in msg and len(msg) < 400, msg
    return msg


@pytest.mark.parametrize(
    "path, fragment",
    [
        ("/proc/self/environ", "under /proc"),
        ("/dev/zero", "under /dev"),
        ("/proc/self/status", "under /proc"),
    ],
)
def test_catalog_refuses_pseudo_files(path, fragment):
    """Defect 12: /proc/self/environ printed the whole environment, /dev/zero read until memory
    ran out; both are refused before any byte is read."""
    if not os.path.exists(path):
        pytest.skip(f"{path} does not exist here")
    msg = _catalog_error(path)
    assert fragment in msg and "regular" in msg
    if "environ" in path:
        for key, value in os.environ.items():
            if len(value) > 6:
                assert value not in msg


def test_catalog_does_not_echo_a_file(tmp_path):
    """Defect 12: ``catalog = "/etc/passwd"`` printed its first line; only a short printable
    prefix of the header is quoted (a stand-in file here)."""
    secret = "root:x:0:0:secret-token-0123456789abcdef:/root:/bin/bash"
    p = tmp_path / "passwd"
    p.write_text(secret + "\n" + "daemon:x:1:1\n")
    msg = _catalog_error(p)
    assert "missing column 'model'" in msg
    assert "secret-token-0123456789abcdef" not in msg and "daemon" not in msg


def test_catalog_refuses_a_fifo(tmp_path):
    """Defect 12: a FIFO hung the loader; it is refused without blocking (subprocess, time limit)."""
    fifo = tmp_path / "benders.csv"
    os.mkfifo(fifo)
    code = (
        "import sys, explorer\n"
        "try:\n    explorer.load_catalog(sys.argv[1])\n"
        "except explorer.CatalogError as e:\n    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code, str(fifo)], capture_output=True, text=True, timeout=60)
    assert "is a FIFO" in out.stdout, out.stderr


def test_catalog_refuses_directories_large_and_binary_files(tmp_path):
    """Defect 12: only a small regular UTF-8 file is a catalog."""
    assert "is a directory" in _catalog_error(tmp_path)
    big = tmp_path / "big.csv"
    big.write_bytes(b"model," + b"x" * (2 << 20))
    assert "at most" in _catalog_error(big)
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"\xff\xfe\x00m\x00o\x00d\x00e\x00l")
    assert "not UTF-8" in _catalog_error(binary)
    nul = tmp_path / "nul.csv"
    nul.write_bytes(b"model,L_max_um\x00,F_b_max_N\n")
    msg = _catalog_error(nul)
    assert "\x00" not in msg


def test_study_catalog_path_to_a_pseudo_file(tmp_path):
    """Defect 12 through a study file: the study names the catalog; the message names both."""
    p = tmp_path / "s.toml"
    p.write_text('[design_space]\ncatalog = "/proc/self/environ"\n')
    with pytest.raises(CatalogError) as exc:
        explorer.load_study(p)
    assert "/proc" in str(exc.value) and "PATH=" not in str(exc.value)


def test_catalog_with_a_bom(tmp_path):
    """Defect 15: a UTF-8 BOM gave "missing column 'model'"; it is accepted."""
    p = tmp_path / "benders.csv"
    p.write_bytes(b"\xef\xbb\xbf" + (CATALOG_HEADER + "MINE,150,45,0.30\n").encode())
    cat = explorer.load_catalog(p)
    assert cat.names == ["MINE"] and cat["MINE"].k_rb == pytest.approx(0.30e6)


@pytest.mark.parametrize(
    "body, fragments",
    [
        (
            "model,L_max_um,F_b_max_N,k_rb_N_per_um,V_max_v\nA,10,10,0.3,100\n",
            ["row 1", "unknown column 'V_max_v'", "did you mean 'V_max_V'"],
        ),
        (
            "model,L_max_um,F_b_max_N,k_rb_N_per_um,heigth_mm\nA,10,10,0.3,1\n",
            ["unknown column 'heigth_mm'", "'height_mm'"],
        ),
        (
            "model,L_max_um,F_b_max_N,k_rb_N_per_um,L_max_um\nA,10,10,0.3,20\n",
            ["row 1", "column 'L_max_um' appears twice"],
        ),
        (CATALOG_HEADER + "A,1e400,10,0.3\n", ["row 2", "'L_max_um'", "'1e400'", "must be finite"]),
        (CATALOG_HEADER + "A,10,nan,0.3\n", ["row 2", "'F_b_max_N'", "'nan'", "must be finite"]),
        (CATALOG_HEADER + "A,10,10,inf\n", ["row 2", "'k_rb_N_per_um'", "must be finite"]),
    ],
)
def test_catalog_columns_and_cells(tmp_path, body, fragments):
    """Defect 15: an optional column's typo was ignored, a duplicated column took the last
    value, 1e400 and nan got "must be > 0"."""
    p = tmp_path / "benders.csv"
    p.write_text(body)
    msg = _catalog_error(p)
    assert str(p) in msg
    for f in fragments:
        assert f in msg, (f, msg)


def test_source_column_is_known(tmp_path):
    """The documented text column ``source`` (catalog/README.md) is not an unknown column."""
    p = tmp_path / "benders.csv"
    p.write_text('model,L_max_um,F_b_max_N,k_rb_N_per_um,source\nA,10,10,0.3,"a, datasheet"\n')
    assert explorer.load_catalog(p).names == ["A"]


# --- defect 16: numba's cache with an unwritable HOME and package directory ----------------


def _read_only_runner(base: Path) -> list[str]:
    """A command prefix under which ``base`` is not writable. Permission bits do not bind root,
    so as root ``base`` is bind-mounted read-only in a private mount namespace (unshare)."""
    for p in [base, *base.rglob("*")]:
        os.chmod(p, (0o755 if p.is_dir() else 0o644) & ~0o222)
    if os.geteuid() != 0:
        return []
    script = 'mount --bind "$0" "$0" && mount -o remount,bind,ro "$0" "$0" && exec "$@"'
    probe = None
    if shutil.which("unshare"):
        probe = subprocess.run(
            ["unshare", "-m", "sh", "-c", script, str(base), "touch", str(base / "x")],
            capture_output=True,
            text=True,
            timeout=30,
        )
    if probe is None or "Read-only file system" not in probe.stderr:
        pytest.skip("running as root without a way to make a directory read-only (unshare -m)")
    return ["unshare", "-m", "sh", "-c", script, str(base)]


def test_cli_runs_with_unwritable_home_and_package(tmp_path):
    """Defect 16: with an unwritable $HOME and site-packages every command died at import
    (``cannot cache function '_pareto_rank_sorted': no locator available``). The package is
    copied into a directory nobody can write (for root: a read-only bind mount), $HOME is in
    it too, and ``explorer evaluate`` works, with numba's cache in a private temporary
    directory."""
    base = tmp_path / "ro"
    site, home = base / "site", base / "home"
    shutil.copytree(
        ROOT / "explorer", site / "explorer", ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc")
    )
    shutil.copytree(ROOT / "catalog", site / "catalog")
    shutil.copy(PAPER, base / "paper.toml")
    home.mkdir()
    try:
        prefix = _read_only_runner(base)
        env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "XDG_", "PYTHON"))}
        env.update(HOME=str(home), PYTHONPATH=str(site), PYTHONDONTWRITEBYTECODE="1")
        code = (
            "import os, sys, explorer\n"
            "from explorer.cli import main\n"
            "print('cache', os.environ.get('NUMBA_CACHE_DIR'))\n"
            "assert explorer.__file__.startswith(sys.argv[1]), explorer.__file__\n"
            "assert not os.access(os.path.dirname(explorer.__file__), os.W_OK) or os.geteuid() == 0\n"
            "sys.exit(main(sys.argv[2:]))\n"
        )
        cmd = [
            *prefix,
            sys.executable,
            "-c",
            code,
            str(site),
            "evaluate",
            str(base / "paper.toml"),
            "--Ar0",
            "0.1",
            "--d",
            "1.0",
            "--bender",
            "CMBR08",
            "--json",
        ]
        res = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
        assert res.returncode == 0, res.stderr[-2000:]
        assert "no locator" not in res.stderr and '"x_max_mm"' in res.stdout
        cache = res.stdout.split("cache ", 1)[1].split("\n", 1)[0]
        assert cache != "None" and not cache.startswith(str(base))
        st = os.lstat(cache)
        assert stat.S_ISDIR(st.st_mode) and not st.st_mode & 0o022
    finally:
        for p in [base, *base.rglob("*")]:
            os.chmod(p, 0o755)


def test_numba_cache_fallback_is_private(tmp_path, monkeypatch):
    """Defect 16: the fallback directory is used only if it is this user's, not a symlink and
    writable by no one else (numba's cache files are pickles)."""
    from explorer.core import numba_env as _numba_env

    pkg = tmp_path / "pkg"
    shutil.copytree(ROOT / "explorer", pkg, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    (pkg / "__pycache__").mkdir()
    monkeypatch.setattr(_numba_env, "_writable_dir", lambda p: str(p).startswith(str(tmp_path / "tmp")))
    monkeypatch.setattr(tempfile, "gettempdir", lambda: str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    env: dict[str, str] = {}
    got = _numba_env.configure_numba_cache(str(pkg), env)
    key = _numba_env.sources_hash(str(pkg))
    assert got == env["NUMBA_CACHE_DIR"] == str(tmp_path / "tmp" / f"explorer-numba-{os.getuid()}" / key)
    # a planted symlink (or a directory others can write) is not used
    planted = tmp_path / "tmp" / f"explorer-numba-{os.getuid()}"
    shutil.rmtree(planted)
    (tmp_path / "elsewhere").mkdir()
    planted.symlink_to(tmp_path / "elsewhere")
    monkeypatch.setattr(tempfile, "mkdtemp", lambda prefix: str(tmp_path / "tmp" / (prefix + "fresh")))
    env = {}
    assert _numba_env.configure_numba_cache(str(pkg), env) == str(tmp_path / "tmp" / "explorer-numba-fresh")
    # the user's own choice is left alone
    env = {"NUMBA_CACHE_DIR": "/mine"}
    assert _numba_env.configure_numba_cache(str(pkg), env) is None and env["NUMBA_CACHE_DIR"] == "/mine"


# --- defects 3, 7, 15: the study file itself ------------------------------------------------


@pytest.mark.parametrize("depth", [100, 2000, 100000])
def test_deeply_nested_toml_is_one_line(tmp_path, depth):
    """Defect 3: a TOML array nested 2000 deep gave a RecursionError traceback."""
    p = tmp_path / "s.toml"
    p.write_text("[design_space]\nbenders = " + "[" * depth + "]" * depth + "\n")
    with pytest.raises(StudyError, match="nested") as exc:
        explorer.load_study(p)
    assert str(p) in str(exc.value)


def test_study_with_a_bom(tmp_path):
    """Defect 15: a UTF-8 BOM broke a study (``Invalid statement (at line 1, column 1)``)."""
    p = tmp_path / "s.toml"
    p.write_bytes(b"\xef\xbb\xbf" + b'[study]\nname = "bom"\n[main_stage]\nspool_diameter = "8 mm"\n')
    s = explorer.load_study(p)
    assert s.name == "bom" and s.main_stage.spool_diameter == pytest.approx(8e-3)


@pytest.mark.parametrize("path", ["/dev/zero", "/proc/self/environ"])
def test_study_path_to_a_pseudo_file(path):
    """Defect 12 for the study file itself: /dev/zero would be read until memory runs out."""
    with pytest.raises(StudyError, match="regular file"):
        explorer.load_study(path)


def test_study_path_to_a_fifo(tmp_path):
    fifo = tmp_path / "s.toml"
    os.mkfifo(fifo)
    code = (
        "import sys, explorer\n"
        "try:\n    explorer.load_study(sys.argv[1])\n"
        "except explorer.StudyError as e:\n    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code, str(fifo)], capture_output=True, text=True, timeout=60)
    assert "is a FIFO" in out.stdout, out.stderr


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


# --- defects 6, 8, 10, 11: schedulers, output paths, one writer, workers ---------------------

SMALL = """
[study]
name = "small"
[design_space]
A_r0 = { min = "0.08 mm^2", max = "0.2 mm^2", n = 13 }
d = { min = "0.8 mm", max = "1.2 mm", n = 9 }
benders = ["CMBR08", "CMBR07"]
[ranking]
top_k = 1
[tests]
steps = ["50 %"]
sines = []
step_repeats = 1
[requirements]
"""


def _small(tmp_path, extra: str = "", name: str = "small.toml") -> Path:
    p = tmp_path / name
    p.write_text(SMALL + extra)
    return p


def _cli(*args, cwd=None, timeout=300, subprocess_=False):
    """``explorer ARGS`` in this process (fast: no imports), or in a subprocess; a
    CompletedProcess-like result (returncode, stdout, stderr)."""
    if subprocess_:
        return subprocess.run(
            [sys.executable, "-m", "explorer.cli", *map(str, args)],
            capture_output=True,
            text=True,
            cwd=cwd,
            timeout=timeout,
        )
    import contextlib
    import io
    import types

    from explorer.cli import main

    out, err = io.StringIO(), io.StringIO()
    old = os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main([str(a) for a in args])
            except SystemExit as exc:
                code = exc.code
    finally:
        os.chdir(old)
    return types.SimpleNamespace(returncode=code, stdout=out.getvalue(), stderr=err.getvalue())


def _one_line_user_error(res, *fragments):
    assert res.returncode == 2, (res.returncode, res.stderr[-2000:])
    assert "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


@pytest.mark.parametrize(
    "extra, fragments",
    [
        ('[execution]\nscheduler = "not a url"\n', ["[execution].scheduler", "'not a url'", "tcp://"]),
        ('[execution]\nscheduler = "tcp://10.0.0.5:99999"\n', ["port 1-65535"]),
        (
            '[execution]\nbackend = "loky"\nscheduler = "tcp://10.0.0.5:8786"\n',
            ["only with backend = 'dask'"],
        ),
    ],
)
def test_bad_schedulers_in_a_study(tmp_path, extra, fragments):
    """Defect 6: a malformed address was a ValueError traceback; with backend = "loky" a
    scheduler was silently ignored."""
    with pytest.raises(StudyError) as exc:
        explorer.load_study(_small(tmp_path, extra))
    for f in fragments:
        assert f in str(exc.value), (f, str(exc.value))


def test_study_scheduler_needs_confirmation(tmp_path):
    """Defect 17: a study file's scheduler is used only when the command line confirms it
    (``--scheduler from-study``); dask exchanges pickled code. Unconfirmed, the run stops before
    connecting anywhere; confirmed, it tries that address (a closed local port here)."""
    p = _small(tmp_path, '[execution]\nscheduler = "tcp://127.0.0.1:9"\n')
    res = _cli("run", p, "--out", tmp_path / "o1", "--no-confirm")
    _one_line_user_error(res, "--scheduler from-study", "pickled")
    from explorer.pipeline import run_pipeline

    with pytest.raises(explorer.ExplorerError, match="from-study"):
        run_pipeline(explorer.load_study(p), tmp_path / "o2")
    # --backend loky on the command line: the study's scheduler is not used, no confirmation needed
    res = _cli("run", p, "--out", tmp_path / "o3", "--no-confirm", "--backend", "loky")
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
def test_run_out_paths(tmp_path, make, fragment):
    """Defect 8: ``run --out FILE`` was a NotADirectoryError traceback."""
    out = make(tmp_path)
    res = _cli("run", _small(tmp_path), "--out", out, "--no-confirm")
    _one_line_user_error(res, "--out", fragment)


@pytest.mark.parametrize(
    "make, fragment",
    [
        (lambda d: (d / "file").write_text("x") and d / "file", "is a file, not a directory"),
        (lambda d: (d / "file").write_text("x") and d / "file" / "sub", "a parent is a file"),
    ],
)
def test_maps_out_paths(tmp_path, make, fragment):
    """``maps --out FILE`` (or a path under a file) was a FileExistsError / NotADirectoryError
    traceback with exit 1; now the one-line user error of run/optimise/datasheet, exit 2,
    before the sweep runs."""
    out = make(tmp_path)
    res = _cli("maps", _small(tmp_path), "--out", out)
    _one_line_user_error(res, "--out", fragment)


def test_run_out_read_only(tmp_path):
    """Defect 8: a read-only ``--out`` was a PermissionError traceback (as root, permission bits
    do not bind: the directory is then a read-only mount point if unshare is available)."""
    ro = tmp_path / "ro"
    ro.mkdir()
    prefix = _read_only_runner(ro) if os.geteuid() == 0 else []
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
                str(_small(tmp_path)),
                "--out",
                str(ro),
                "--no-confirm",
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        _one_line_user_error(res, "--out", str(ro))
    finally:
        os.chmod(ro, 0o755)


def test_second_run_into_a_locked_directory(tmp_path):
    """Defect 10: a second run into a directory another run holds stops at once with one line
    naming the holder (user-error status), and deletes none of its files."""
    from explorer.core.outdir import OutputLock

    out = tmp_path / "out"
    (out / "cache").mkdir(parents=True)
    half = out / "cache" / ".abc.json.x1.tmp"  # the holder's half-written file
    half.write_text("{")
    with OutputLock(out, command="explorer run other.toml"):
        res = _cli("run", _small(tmp_path), "--out", out, "--no-confirm", subprocess_=True)
        line = _one_line_user_error(res, "--out", f"process {os.getpid()}", "explorer run other.toml")
        assert "in use" in line
        assert half.exists()


def test_stale_temps_removed_only_under_the_lock_and_never_through_a_symlink(tmp_path):
    """Defect 10: a starting run deleted every ``.*.tmp`` of ``cache/`` and ``histories/``,
    also in whatever directory ``cache/`` was a symlink to. Now: under the lock, in the run's
    own directories only."""
    from explorer.core.outdir import OutputLock

    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    (out / "histories").mkdir(parents=True)
    elsewhere.mkdir()
    (out / "cache").symlink_to(elsewhere)
    theirs = elsewhere / ".someone.json.tmp"
    theirs.write_text("{")
    stale = out / "histories" / ".k.npz.x.tmp"
    stale.write_text("")
    linked = out / "histories" / ".link.tmp"
    target = tmp_path / "target.txt"
    target.write_text("keep")
    linked.symlink_to(target)
    lock = OutputLock(out)
    with pytest.raises(RuntimeError):
        lock.remove_stale_temps()  # not without the lock
    with lock:
        assert lock.remove_stale_temps() == 2  # the stale file and the symlink itself
    assert theirs.exists() and not stale.exists() and not linked.is_symlink() and target.read_text() == "keep"
    # a whole run into that directory keeps the foreign file too
    res = _cli("run", _small(tmp_path), "--out", out, "--no-confirm")
    assert res.returncode == 0, res.stderr[-2000:]
    assert theirs.exists()


def _children(pid: int) -> list[int]:
    """Every descendant of ``pid`` (from /proc)."""
    parents = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat_ = Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            parents[int(d)] = int(stat_.rsplit(")", 1)[1].split()[1])
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parents.items() if pp == p]
        out += kids
        todo += kids
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")  # a zombie has exited (its reaper may be slow)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc (Linux)")
def test_workers_die_with_a_killed_run(tmp_path):
    """Defect 11: after kill -9 of ``explorer run`` with a real loky pool (min_parallel = 0),
    no worker or resource tracker of that run is alive 5 s later (they lived on for minutes)."""
    import signal
    import time

    p = _small(tmp_path, '[execution]\nbackend = "loky"\njobs = 2\nmin_parallel = 0\n')
    text = p.read_text().replace("top_k = 1", "top_k = 40").replace("sines = []", 'sines = ["5 Hz"]')
    text = text.replace(
        'A_r0 = { min = "0.08 mm^2", max = "0.2 mm^2", n = 13 }',
        'A_r0 = { min = "0.08 mm^2", max = "0.3 mm^2", n = 60 }',
    )
    p.write_text(text)
    run = subprocess.Popen(
        [sys.executable, "-m", "explorer.cli", "run", str(p), "--out", str(tmp_path / "o")],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    kids: list[int] = []
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and run.poll() is None:
            kids = _children(run.pid)
            cmds = [Path(f"/proc/{k}/cmdline").read_bytes() for k in kids if _alive(k)]
            if sum(b"loky" in c and b"resource_tracker" not in c for c in cmds) >= 2:
                time.sleep(0.5)
                kids = _children(run.pid)
                break
            time.sleep(0.1)
        assert run.poll() is None, "the run ended before its workers could be seen: make it longer"
        assert len(kids) >= 2, kids
        os.kill(run.pid, signal.SIGKILL)
        run.wait(timeout=30)
        time.sleep(5)
        alive = [k for k in kids if _alive(k)]
        assert not alive, [Path(f"/proc/{k}/cmdline").read_bytes()[:120] for k in alive]
        # nobody holds the dead run's stdout any more: reading it reaches end-of-file (a stray
        # worker holding the pipe would block the read: read in a thread, with a deadline)
        import threading

        got: list[bytes] = []
        reader = threading.Thread(target=lambda: got.append(run.stdout.read()), daemon=True)
        reader.start()
        reader.join(timeout=30)
        assert not reader.is_alive(), "the dead run's stdout is still held open (no end-of-file in 30 s)"
        assert got and isinstance(got[0], bytes), got
    finally:
        if run.poll() is None:
            run.kill()
        for k in set(kids) | set(_children(run.pid)):  # orphans too, should the test fail
            try:
                os.kill(k, signal.SIGKILL)
            except ProcessLookupError:
                pass
        run.stdout.close()


# --- defects 4, 5: the optimiser's searches and its study keys -------------------------------


@pytest.mark.parametrize(
    "key, value",
    [
        ("damping", "10000 N*s/m"),
        ("max_velocity", "1e300 m/s"),
        ("spool_end_area", "1e-9 mm^2"),
    ],
)
def test_optimiser_answers_when_no_A_r0_operates(tmp_path, key, value):
    """Defect 4: with no operating point for any A_r0 the optimiser stepped A_lo ulp by ulp for
    ever (``explorer run`` hung the same way). Now a bounded search and a one-line diagnosis:
    exit status 4 (valid study, no feasible design), under a time limit (SIGALRM)."""
    from _fuzz import time_limit

    p = tmp_path / "s.toml"
    p.write_text(f'[main_stage]\n{key} = "{value}"\n[optimise]\nobjective = "stroke_margin"\npoints = 5\n')
    with time_limit(120):
        res = _cli("optimise", p, "--out", tmp_path / "o")
    assert res.returncode == 4, (res.returncode, res.stderr[-2000:])
    assert "operating point" in res.stdout and "nan" not in res.stdout.split("outputs:")[0]


def test_first_operating_is_bounded():
    """Defect 4, the search itself: an operating flag that is never true gives +inf after a
    bounded number of evaluations; one that turns true inside the range gives its edge."""
    from explorer.analysis.optimise.context import MAX_BISECT, MAX_ULP_STEPS, first_operating

    class Stage:
        def __init__(self, edge):
            self.edge, self.calls = edge, 0

        def ar0_quantities(self, A):
            self.calls += 1
            return (None, None, None, None, A > self.edge)

    never = Stage(math.inf)
    assert first_operating(never, 1e-8, 1e-6) == math.inf
    assert never.calls <= MAX_ULP_STEPS + 1
    edge = Stage(3e-7)
    got = first_operating(edge, 1e-8, 1e-6)
    assert 3e-7 < got <= 3e-7 * (1 + 1e-12) and edge.calls <= MAX_ULP_STEPS + MAX_BISECT + 2


@pytest.mark.parametrize(
    "points, ok",
    [(9223372036854775807, False), (10000000, False), (2001, False), (2000, True), (2, True), (1, False)],
)
def test_optimise_points_bounded(tmp_path, points, ok):
    """Defect 4: ``[optimise] points = 9223372036854775807`` was an IndexError, 10000000 hung."""
    p = tmp_path / "s.toml"
    p.write_text(f"[optimise]\npoints = {points}\n")
    if ok:
        assert explorer.load_study(p).optimise.points == points
    else:
        with pytest.raises(StudyError, match="from 2 to 2000"):
            explorer.load_study(p)


def test_optimise_benders_checked_at_load(tmp_path):
    """Defect 5: ``[optimise.requirements] benders = ["CMBR99"]`` passed load; ``run`` simulated
    first, then failed without naming the file."""
    p = tmp_path / "s.toml"
    p.write_text('[optimise]\n[optimise.requirements]\nbenders = ["CMBR99"]\n')
    with pytest.raises(CatalogError) as exc:
        explorer.load_study(p)
    msg = str(exc.value)
    assert (
        str(p) in msg and "[optimise.requirements].benders" in msg and "'CMBR99'" in msg and "CMBR08" in msg
    )


def test_optimise_out_file(tmp_path):
    """Defect 8: ``optimise --out FILE`` was a FileExistsError traceback."""
    f = tmp_path / "file"
    f.write_text("x")
    p = tmp_path / "s.toml"
    p.write_text("[optimise]\npoints = 3\n")
    _one_line_user_error(_cli("optimise", p, "--out", f), "--out", "is a file")


# --- defects 8, 9, 14: simulate's arguments, output grids -------------------------------------

SIM = ["simulate", PAPER, "--Ar0", "0.1", "--d", "1.0", "--bender", "CMBR08"]


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--sine", "nan"], "must be finite"),  # was ValueError
        (["--sine", "inf"], "must be finite"),  # was ZeroDivisionError
        (["--sine", "1e-6 Hz"], "plausible"),  # tried to allocate 3.6 TiB
        (["--sine", "0.01"], "GiB"),  # 7.5 GiB
        (["--sine", "0.01 Hz"], "set the study's [solver] output_step between"),  # no option of the command
        (["--sine", "0.05"], "the command line has no option for it), or give a higher --sine"),
        (["--sine", "1e9 Hz"], "plausible"),  # "succeeded" with +10.9 dB
        (["--step", "1", "--Ar0", "1e300 mm^2"], "plausible"),  # was ZeroDivisionError
        (["--sine", "50", "--amplitude", "1e-300 mm"], "plausible"),  # reported 5644 dB
        (["--step", "0.5", "--d", "1e-300 mm"], "plausible"),  # an opening of 3e293 mm
        (["--step", "0.5", "--plot", "."], "is a directory"),  # was IsADirectoryError
        (["--step", "0.5", "--plot", "/proc/x.html"], "--plot"),
    ],
)
def test_simulate_arguments(tmp_path, args, fragment):
    """Defects 8 and 9: each bad simulate argument is one line and exit status 2."""
    res = _cli(*SIM, *args, cwd=tmp_path, timeout=120)
    assert res.returncode == 2, (res.returncode, res.stderr[-2000:])
    assert "Traceback" not in res.stderr and fragment in res.stderr, res.stderr


def test_coarse_output_grid_is_refused(tmp_path):
    """Defect 14: ``[solver] output_step = "1 s"`` reported success, with a 50 Hz phase lag of
    3e-13 deg and 0 % overshoot. The run and simulate refuse it with the value that works
    (independent numbers: 1/(50 x 50 Hz) = 0.4 ms; 0.8 x 0.3 mm / (1.1 x 0.25 m/s) / 20 = 43.6 µs)."""
    from explorer.physics.transient import SineTest, StepTest
    from explorer.physics.transient.grid import check_output_grid

    with pytest.raises(StudyError, match=r"output_step <= 0\.4 ms"):
        check_output_grid(SineTest(frequency=50.0, amplitude=1e-3), 1.0, 0.25)
    with pytest.raises(StudyError, match="output_step <= 43.6 µs"):
        check_output_grid(StepTest(step=0.3e-3), 1e-3, 0.25)
    check_output_grid(SineTest(frequency=50.0, amplitude=1e-3), 0.4e-3, 0.25)  # the bound itself works
    check_output_grid(StepTest(step=0.3e-3), 1e-5, 0.25)  # the default grid works
    p = tmp_path / "s.toml"
    p.write_text(PAPER.read_text().replace("[ranking]", '[solver]\noutput_step = "1 s"\n\n[ranking]'))
    _one_line_user_error(_cli("run", p, "--out", tmp_path / "o"), "output_step", "µs")
    _one_line_user_error(
        _cli("simulate", p, "--Ar0", "0.1", "--d", "1.0", "--bender", "CMBR08", "--sine", "50"),
        "output_step <= 0.4 ms",
    )


# --- defect 13: memory of the sweep -----------------------------------------------------------


def test_sweep_refuses_a_grid_beyond_memory_up_front(tmp_path, monkeypatch):
    """Defect 13: the grid-size limit counted points, not memory (A_r0 n = 999000, d n = 333,
    6 benders passed, then failed after 21 s allocating 5.3 GiB). With a budget of 20 MB the
    same rule refuses a 3.6e6-point grid before sweeping it, naming the memory it would need."""
    import explorer.analysis.survey.grid_sweep as sw
    from explorer.analysis.survey.study_survey import run_study

    p = tmp_path / "s.toml"
    p.write_text('[design_space]\nA_r0 = { min = "0.05 mm^2", max = "0.4 mm^2", n = 5000 }\n')
    study = explorer.load_study(p)
    monkeypatch.setattr(sw, "memory_budget", lambda: 20 << 20)
    calls = []
    kernel = "_free_kernel" if study.design_space.x0_free else "_grid_kernel"  # the default x0 is free
    real = getattr(sw, kernel)
    monkeypatch.setattr(sw, kernel, lambda *a: calls.append(len(a[0])) or real(*a))
    with pytest.raises(StudyError) as exc:
        run_study(study)
    msg = str(exc.value)
    assert "[design_space]" in msg and "GiB" in msg and "feasible" in msg and str(p) in msg
    assert len(calls) == 1 and calls[0] < 5000  # only the sample was swept
    monkeypatch.setattr(sw, "memory_budget", lambda: 8 << 30)
    assert run_study(study).summary()["feasible"] > 0  # the same grid runs with the memory


def test_api_simulate_refuses_a_test_too_long_for_memory():
    """Defect 9 through the API: ``explorer.simulate`` with a 0.01 Hz sine (500 s of 10 µs
    samples, about 7.5 GiB) is refused before any allocation, naming the output_step that works."""
    from explorer.physics.transient import SineTest

    with pytest.raises(StudyError, match="set output_step between"):
        explorer.simulate(
            explorer.load_study(PAPER),
            {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"},
            SineTest(frequency=0.01, amplitude=1e-3),
        )


def test_run_answers_when_no_A_r0_operates(tmp_path):
    """Defect 4 through ``explorer run`` (it hung the same way as the optimiser): the paper's
    study with ``damping = "10000 N*s/m"`` ends with exit status 4 and the diagnosis."""
    from _fuzz import time_limit

    p = tmp_path / "s.toml"
    p.write_text(PAPER.read_text().replace('damping = "10 N*s/m"', 'damping = "10000 N*s/m"'))
    with time_limit(180):
        res = _cli("run", p, "--out", tmp_path / "o")
    assert res.returncode == 4, (res.returncode, res.stderr[-2000:])
    assert "no feasible design" in res.stdout and "Traceback" not in res.stderr


def test_a_planted_optimiser_pickle_is_not_loaded(tmp_path, monkeypatch):
    """The optimiser's memo is a pickle in the run's output directory, which may come from
    anywhere: a file not signed with this user's key is never unpickled (it would run code)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    memo._signing_key.cache_clear()
    study = explorer.load_study(ROOT / "studies" / "paper.toml")
    calls = []

    def fake_optimise(s):
        calls.append(s)
        return {"answer": len(calls)}

    cache = tmp_path / "out" / "cache"
    assert memo.cached_optimise(study, cache, fake_optimise) == {"answer": 1}
    assert memo.cached_optimise(study, cache, fake_optimise) == {"answer": 1}  # signed: read back
    assert len(calls) == 1
    (path,) = (cache / memo.MEMO_DIR).glob("optimise-*.pkl")

    class Boom:
        def __reduce__(self):
            return (pytest.fail, ("a planted pickle was loaded",))

    path.write_bytes(b"x" * 32 + pickle.dumps(Boom()))  # a forged signature
    assert memo.cached_optimise(study, cache, fake_optimise) == {"answer": 2}  # recomputed instead
    memo._signing_key.cache_clear()


def test_numba_cache_is_keyed_on_the_compiled_sources(tmp_path, monkeypatch):
    """numba keys a cached kernel on its own file only: the integrator (solver.py) would keep a
    stale compiled right-hand side after model.py changed. The cache directory is named after a
    hash of every compiled source, so an edit to any of them gives a fresh cache."""
    from explorer.core import numba_env as _numba_env

    pkg = tmp_path / "pkg"
    shutil.copytree(ROOT / "explorer", pkg, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    env: dict[str, str] = {}
    first = _numba_env.configure_numba_cache(str(pkg), env)
    assert first.startswith(str(tmp_path / "xdg")) and first.endswith(_numba_env.sources_hash(str(pkg)))
    with open(pkg / "physics" / "transient" / "model.py", "a") as fh:  # a change to the callee's file only
        fh.write("\n# edited\n")
    env = {}
    second = _numba_env.configure_numba_cache(str(pkg), env)
    assert second != first and os.path.isdir(second)


@pytest.mark.parametrize("backend", ["serial", "loky"])
def test_ctrl_c_during_simulations_stops_the_run(tmp_path, backend):
    """Ctrl-C while simulations run stops ``explorer run`` within seconds, exit status 130 and one
    line, no traceback. A SIGINT landing in a compiled simulation was lost in numba's boxing of
    its result and the run carried on to the end (explorer.core.interrupt); under loky the pool's
    background batch is cancelled too."""
    import signal
    import time

    p = _small(
        tmp_path,
        f'[execution]\nbackend = "{backend}"\njobs = 2\nmin_parallel = 0\n'
        '[unknowns]\nsamples = 64\n[tuning]\nmode = "fixed"\n',
    )
    # 3 designs x 2 tests x 65 band points: several seconds of simulations after the first band run
    p.write_text(
        p.read_text()
        .replace("top_k = 1", "top_k = 3")
        .replace('steps = ["50 %"]', 'steps = ["50 %", "100 %"]')
        .replace("step_repeats = 1", "step_repeats = 3")
    )
    out = tmp_path / "o"
    run = subprocess.Popen(
        [sys.executable, "-m", "explorer.cli", "run", str(p), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 120
        while (
            time.monotonic() < deadline
            and run.poll() is None
            and not any((out / "cache" / "bands").glob("*.json"))
        ):
            time.sleep(0.02)
        assert run.poll() is None, "the run ended before its first band run was stored: make it longer"
        time.sleep(0.3)  # inside the bands' simulations now
        t = time.monotonic()
        run.send_signal(signal.SIGINT)
        stdout, stderr = run.communicate(timeout=30)
        took = time.monotonic() - t
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 130, (run.returncode, stderr[-2000:])
    assert took < 10, took
    assert "interrupted" in stderr and "Traceback" not in stderr, stderr[-2000:]
    assert not (out / "ranked.csv").exists()  # it stopped: no outputs written


def test_a_handled_ctrl_c_is_forgotten(capsys):
    """The recorded SIGINT (explorer.core.interrupt) makes every later simulation raise until it is
    handled; the command line forgets it once it has reported the interrupt, so that a later
    call in the same process (these tests, a notebook) runs normally."""
    import signal

    from explorer.cli.commands import main
    from explorer.core import interrupt as _interrupt

    previous = signal.getsignal(signal.SIGINT)
    try:
        _interrupt.install()
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):  # the handler runs at the next bytecode
                pass
        assert _interrupt.pending()
        with pytest.raises(KeyboardInterrupt):
            _interrupt.check()
        assert main(["catalog"]) == 0  # a new command forgets what was recorded before it
        assert not _interrupt.pending()
        _interrupt.check()  # no longer raises
    finally:
        signal.signal(signal.SIGINT, previous)
        _interrupt.forget()
