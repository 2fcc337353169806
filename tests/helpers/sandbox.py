"""A directory nobody can write, also for root."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest


def read_only_runner(base: Path) -> list[str]:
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
