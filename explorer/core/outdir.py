"""Output directories: checked before a run writes, and one writer per directory.

Two runs into one ``--out`` used to kill each other: a starting run deleted every ``.*.tmp``
of ``cache/`` and ``histories/``, including the other run's half-written files, and in
whatever directory ``cache/`` was a symlink to. Now a run holds :class:`OutputLock` (a
``filelock`` lock on ``<out>/.explorer.lock``; the operating system releases it when the
holder dies, even by SIGKILL) for its whole duration; a second run into the same directory
stops at once with one line naming the process that holds it. Leftover temporary files of an
earlier, interrupted run are removed only under the lock (:meth:`OutputLock.remove_stale_temps`),
only in the run's own directories, and never through a symlink.
"""

from __future__ import annotations

import json
import os
import socket
import stat
import time
from pathlib import Path

from filelock import FileLock, Timeout

from explorer.core.errors import ExplorerError

__all__ = [
    "OutputError",
    "OutputBusy",
    "OutputLock",
    "prepare_output_dir",
    "check_output_file",
    "LOCK_NAME",
    "OWNER_NAME",
]

LOCK_NAME = ".explorer.lock"
OWNER_NAME = ".explorer.lock.owner"
#: what a leftover temporary file of this package's atomic writes looks like (".name.<random>.tmp")
_TEMP_PREFIX, _TEMP_SUFFIX = ".", ".tmp"


class OutputError(ExplorerError):
    """An output path cannot be used: a file where a directory is needed, no permission, ..."""


class OutputBusy(OutputError):
    """Another process is writing into the same output directory."""


def _why(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def prepare_output_dir(path, what: str = "--out") -> Path:
    """``path`` as an existing, writable directory (created with its parents if needed).

    Raises
    ------
    OutputError
        ``path`` (or a parent) is a file, or cannot be created or written; the message names
        the option and the path.
    """
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{what} {out}: is a file, not a directory; give a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise OutputError(f"{what} {out}: a parent is a file, not a directory") from None
    except NotADirectoryError:
        raise OutputError(f"{what} {out}: a parent is a file, not a directory") from None
    except OSError as exc:
        raise OutputError(f"{what} {out}: cannot create the directory ({_why(exc)})") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise OutputError(f"{what} {out}: the directory is not writable (permission denied)")
    return out


def check_output_file(path, what: str) -> Path:
    """``path`` as a file that can be written: not a directory, its directory writable."""
    p = Path(path)
    if p.is_dir():
        raise OutputError(f"{what} {p}: is a directory; give a file name, e.g. {p / 'plot.html'}")
    parent = p.parent if str(p.parent) else Path(".")
    if parent.exists() and not parent.is_dir():
        raise OutputError(f"{what} {p}: {parent} is a file, not a directory")
    if parent.exists() and not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{what} {p}: the directory {parent} is not writable (permission denied)")
    if p.exists() and not os.access(p, os.W_OK):
        raise OutputError(f"{what} {p}: the file is not writable (permission denied)")
    return p


class OutputLock:
    """Exclusive use of an output directory for one run (a context manager).

    ``command`` is written beside the lock (pid, host, command, start time) so that a second
    run can say who holds the directory.
    """

    def __init__(self, out_dir, command: str = "explorer run", what: str = "--out"):
        self.out = Path(out_dir)
        self.command = command
        self.what = what
        self._lock: FileLock | None = None

    @property
    def held(self) -> bool:
        return self._lock is not None and self._lock.is_locked

    def _holder(self) -> str:
        try:
            info = json.loads((self.out / OWNER_NAME).read_text(encoding="utf-8")[:4096])
            return (
                f"process {int(info['pid'])} on {str(info.get('host', '?'))[:64]} "
                f"({str(info.get('command', '?'))[:80]}, since {str(info.get('started', '?'))[:32]})"
            )
        except (OSError, ValueError, KeyError, TypeError):
            return "another process"

    def acquire(self) -> OutputLock:
        out = prepare_output_dir(self.out, self.what)
        lock_path = out / LOCK_NAME
        if lock_path.is_symlink() or (lock_path.exists() and not lock_path.is_file()):
            raise OutputError(f"{self.what} {out}: {LOCK_NAME} is not a regular file; remove it")
        lock = FileLock(str(lock_path), timeout=0, thread_local=False)
        try:
            lock.acquire()
        except Timeout:
            raise OutputBusy(
                f"{self.what} {out}: in use by {self._holder()}; wait for it to finish "
                "or choose another output directory"
            ) from None
        except OSError as exc:
            raise OutputError(f"{self.what} {out}: cannot lock the directory ({_why(exc)})") from None
        self._lock = lock
        owner = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "command": self.command,
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        tmp = out / f"{OWNER_NAME}.{os.getpid()}{_TEMP_SUFFIX}"
        try:
            tmp.write_text(json.dumps(owner), encoding="utf-8")
            os.replace(tmp, out / OWNER_NAME)
        except OSError:
            pass  # the lock holds; only the message is poorer
        return self

    def release(self) -> None:
        if self._lock is not None:
            try:
                (self.out / OWNER_NAME).unlink(missing_ok=True)
            except OSError:
                pass
            self._lock.release()
            self._lock = None

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()

    def remove_stale_temps(self, subdirs=("cache", "histories")) -> int:
        """Remove the leftover ``.*.tmp`` files of an interrupted run from the output directory
        and its ``subdirs``; only while the lock is held, never following a symlink (a
        symlinked ``subdir`` is left alone). Returns how many files were removed."""
        if not self.held:
            raise RuntimeError("remove_stale_temps needs the output lock")
        removed = 0
        flags = os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_NOFOLLOW", 0)
        try:
            top = os.open(self.out, flags)
        except OSError:
            return 0
        try:
            removed += self._clean(top)
            for name in subdirs:
                try:
                    st = os.stat(name, dir_fd=top, follow_symlinks=False)
                except OSError:
                    continue
                if not stat.S_ISDIR(st.st_mode):  # a symlink (or a file) is not ours to clean
                    continue
                try:
                    fd = os.open(name, flags, dir_fd=top)
                except OSError:
                    continue
                try:
                    removed += self._clean(fd)
                finally:
                    os.close(fd)
        finally:
            os.close(top)
        return removed

    @staticmethod
    def _clean(dir_fd: int) -> int:
        n = 0
        with os.scandir(dir_fd) as entries:
            for e in entries:
                if not (e.name.startswith(_TEMP_PREFIX) and e.name.endswith(_TEMP_SUFFIX)):
                    continue
                if e.is_dir(follow_symlinks=False):
                    continue
                try:
                    os.unlink(e.name, dir_fd=dir_fd)  # a symlink itself, never its target
                    n += 1
                except FileNotFoundError:
                    pass
        return n
