"""The package's own source, named by module: what the content keys of cached results hash.

A cache key that depends on code names the modules it depends on (``"explorer.physics.transient"``,
a package: every module in it). A name that no longer resolves to a file raises, so a module that
moves cannot silently drop out of the keys that hash it. Nothing here imports the modules it reads
(:mod:`explorer.core.numba_env` runs before numba, and before the rest of the package, is loaded).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

__all__ = ["PACKAGE_ROOT", "module_files", "source_hash"]

#: the directory of the ``explorer`` package
PACKAGE_ROOT = Path(__file__).resolve().parent.parent


def module_files(*names: str, root: Path = PACKAGE_ROOT) -> list[Path]:
    """The source files of the named modules, in order; a package stands for all its modules."""
    files: list[Path] = []
    for name in names:
        parts = name.split(".")
        if parts[0] != "explorer":
            raise ValueError(f"{name}: not a module of the explorer package")
        path = root.joinpath(*parts[1:])
        if path.is_dir():
            files.extend(sorted(path.rglob("*.py")))
        elif path.with_suffix(".py").is_file():
            files.append(path.with_suffix(".py"))
        else:
            raise ModuleNotFoundError(f"{name}: no such module in {root} (a cache key names it)")
    return files


def source_hash(*names: str, seed: str = "", root: Path = PACKAGE_ROOT) -> str:
    """sha256 (hex) of ``seed`` and of each named module's path in the package and bytes."""
    h = hashlib.sha256(seed.encode())
    for f in module_files(*names, root=root):
        h.update(f.relative_to(root).as_posix().encode())
        h.update(f.read_bytes())
    return h.hexdigest()
