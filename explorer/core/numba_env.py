"""Where numba caches compiled code, decided before numba is imported.

The compiled kernels use ``@njit(cache=True)``. numba looks for a writable cache directory in
this order: ``$NUMBA_CACHE_DIR``, the ``__pycache__`` next to the source, the user-wide cache
(``$XDG_CACHE_HOME/numba`` or ``~/.cache/numba``); when none is writable it raises
``RuntimeError: cannot cache function ...: no locator available`` at import, so an ordinary
install into a read-only site-packages with a read-only ``$HOME`` could not start.

This module runs first in ``explorer/__init__.py``. It does not import numba (numba reads
``NUMBA_CACHE_DIR`` once, when it is imported). When the user has set ``NUMBA_CACHE_DIR`` it
does nothing. Otherwise, when the package's own ``__pycache__`` directories and the user-wide
cache are not writable, it points ``NUMBA_CACHE_DIR`` at a private temporary directory:
``<tmp>/explorer-numba-<uid>``, created with mode 0700 and used only if it is a real
directory (not a symlink) owned by this user and writable by no one else, because numba's
cache files are pickles and loading one planted by another user would run their code; if that
directory cannot be used, a fresh ``tempfile.mkdtemp()`` (compiled code cached for this process
and its workers only). Worker processes inherit the variable. If no temporary directory is
writable at all, numba's own behaviour is left unchanged.

Stale code: numba keys a cached function on its own source file only, so a kernel that calls
a jitted function of another file (the integrator ``rodas4`` in solver.py calls ``rhs`` of
model.py) keeps its old compiled callee after that other file changes: an edited model would
silently run the old physics. So, unless the user set ``NUMBA_CACHE_DIR``, the cache goes to a
directory named after a hash of every source file that holds compiled code
(:data:`COMPILED_SOURCES`): ``~/.cache/explorer/numba/<hash>`` (or the private temporary
directory above with the hash appended). A changed source gives a fresh directory, so
everything is recompiled (a few seconds once).
"""

from __future__ import annotations

import os
import stat
import sys
import tempfile
from pathlib import Path

from explorer.core.sources import PACKAGE_ROOT, source_hash

__all__ = ["configure_numba_cache", "CACHE_ENV", "COMPILED_SOURCES", "sources_hash"]

CACHE_ENV = "NUMBA_CACHE_DIR"

#: the modules whose functions numba compiles, or that those call (tests/core checks that every
#: module using the compiled-kernel decorators is named here)
COMPILED_SOURCES = (
    "explorer.physics.transient.model",
    "explorer.physics.transient.solver",
    "explorer.physics.transient.system",
    "explorer.analysis.survey.grid_sweep",
    "explorer.analysis.survey.ranking",
    "explorer.analysis.robust.tolerances",
    "explorer.core.jit",
)


def sources_hash(root: str) -> str:
    """sha256 (first 16 hex digits) of the compiled sources' names and bytes (a module that no
    longer exists raises: it would otherwise drop out of the key)."""
    return source_hash(*COMPILED_SOURCES, root=Path(root))[:16]


def _writable_dir(path: str) -> bool:
    """True if ``path`` exists or can be made, and a file can be created in it (numba's test)."""
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def _user_wide_cache() -> str:
    """numba's user-wide cache directory (numba.misc.appdirs.user_cache_dir("numba"))."""
    if sys.platform == "darwin":
        return os.path.join(os.path.expanduser("~/Library/Caches"), "numba")
    if os.name == "nt":
        base = os.environ.get("LOCALAPPDATA") or os.path.expanduser("~")
        return os.path.join(base, "numba", "Cache")
    return os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "numba")


def _package_dirs(root: str) -> list[str]:
    """Every directory of the package that holds Python source (numba caches next to it)."""
    out = []
    for here, dirs, files in os.walk(root):
        dirs[:] = [d for d in dirs if d != "__pycache__" and not d.startswith(".")]
        if any(f.endswith(".py") for f in files):
            out.append(here)
    return out


def _private_dir(path: str) -> bool:
    """True if ``path`` is a directory (not a symlink) of this user that only this user can write."""
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    except OSError:
        return False
    try:
        st = os.lstat(path)
    except OSError:
        return False
    if not stat.S_ISDIR(st.st_mode):
        return False
    if hasattr(os, "getuid") and st.st_uid != os.getuid():
        return False
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return False
    return _writable_dir(path)


def configure_numba_cache(package_root: str | None = None, environ=os.environ) -> str | None:
    """Set ``NUMBA_CACHE_DIR`` to a private temporary directory when numba would find no
    writable cache; return the directory set, or None when nothing was changed."""
    if environ.get(CACHE_ENV):
        return None
    root = package_root or str(PACKAGE_ROOT)
    key = sources_hash(root)
    keyed = os.path.join(os.path.dirname(_user_wide_cache()), "explorer", "numba", key)
    if _writable_dir(keyed):
        return _set(environ, keyed)
    try:
        tmp = tempfile.gettempdir()
    except (OSError, FileNotFoundError):
        return None
    uid = os.getuid() if hasattr(os, "getuid") else os.getpid()
    path = os.path.join(tmp, f"explorer-numba-{uid}")
    if _private_dir(path) and _writable_dir(os.path.join(path, key)):
        return _set(environ, os.path.join(path, key))
    if not _private_dir(path):
        try:
            path = tempfile.mkdtemp(prefix="explorer-numba-")
        except OSError:
            return None
    return _set(environ, path)


def _set(environ, path: str) -> str:
    environ[CACHE_ENV] = path
    config = sys.modules.get("numba.core.config")
    if config is not None and environ is os.environ:  # numba imported before explorer
        config.CACHE_DIR = path
    return path


configure_numba_cache()
