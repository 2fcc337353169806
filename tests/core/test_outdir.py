"""Output directories (explorer.core.outdir): one writer per directory, and stale temporary
files removed only under the lock and never through a symlink."""

from __future__ import annotations

import os

import pytest
from helpers.cli import one_line_user_error, run_explorer


@pytest.mark.slow
def test_second_run_into_a_locked_directory(tmp_path, one_step_study_file):
    """Defect 10: a second run into a directory another run holds stops at once with one line
    naming the holder (user-error status), and deletes none of its files."""
    from explorer.core.outdir import OutputLock

    out = tmp_path / "out"
    (out / "cache").mkdir(parents=True)
    half = out / "cache" / ".abc.json.x1.tmp"  # the holder's half-written file
    half.write_text("{")
    with OutputLock(out, command="explorer run other.toml"):
        res = run_explorer("run", one_step_study_file(), "--out", out, "--no-confirm", subprocess_=True)
        line = one_line_user_error(res, "--out", f"process {os.getpid()}", "explorer run other.toml")
        assert "in use" in line
        assert half.exists()


def test_stale_temps_removed_only_under_the_lock_and_never_through_a_symlink(tmp_path, one_step_study_file):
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
    res = run_explorer("run", one_step_study_file(), "--out", out, "--no-confirm")
    assert res.returncode == 0, res.stderr[-2000:]
    assert theirs.exists()
