"""Where numba caches compiled code (explorer.core.numba_env): a private fallback when HOME and
the package are not writable, and a cache directory keyed on every compiled source."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import tempfile

from helpers.paths import PAPER, ROOT
from helpers.sandbox import read_only_runner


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
        prefix = read_only_runner(base)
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
