"""File output at the bottom of the house: atomic writes and the one JSON dumper.

Every file the tool writes goes through here: a temporary file in the same directory, fsync,
then a rename, so a reader sees the old file or the complete new one, never a part. The JSON
dumper writes numpy scalars and arrays as numbers and every non-finite number as ``null``
(valid JSON).
"""

from __future__ import annotations

import gzip
import json
import math
import os
import stat
import tempfile
from pathlib import Path

import numpy as np

from explorer.core.errors import StudyError

__all__ = [
    "write_bytes_atomic",
    "write_text_atomic",
    "write_csv_atomic",
    "dumps",
    "null_non_finite",
    "read_text_file",
    "PSEUDO_ROOTS",
]

#: pseudo file systems whose "files" are not data (they may hold secrets, or never end)
PSEUDO_ROOTS = ("/proc", "/sys", "/dev")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _umask()


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that the file is either absent, old, or complete
    (a temporary file in the same directory, fsync, then a rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the usual mode
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def write_text_atomic(path: Path, text: str) -> None:
    """Atomic text write (see :func:`write_bytes_atomic`)."""
    write_bytes_atomic(path, text.encode("utf-8"))


def write_csv_atomic(path: Path, frame) -> None:
    """Atomic CSV write of a pandas frame; gzip-compressed when ``path`` ends in ``.gz``."""
    text = frame.to_csv(index=False, float_format="%.10g")
    if str(path).endswith(".gz"):
        write_bytes_atomic(path, gzip.compress(text.encode("utf-8"), mtime=0))
    else:
        write_text_atomic(path, text)


def _json_default(o):
    if isinstance(o, np.generic):
        return null_non_finite(o.item())
    if isinstance(o, np.ndarray):
        return null_non_finite(o.tolist())
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def null_non_finite(obj):
    """``obj`` with every non-finite float (in dicts, lists and tuples) replaced by None."""
    if isinstance(obj, dict):
        return {k: null_non_finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [null_non_finite(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps(obj) -> str:
    """JSON of ``obj``: numpy scalars as numbers, NaN and infinities as null (valid JSON)."""
    return json.dumps(null_non_finite(obj), indent=2, default=_json_default, allow_nan=False)


def read_text_file(path, *, what: str, limit: int, error=StudyError, name: str | None = None) -> str:
    """The text of the user's input file ``path``: a regular file (no device, FIFO, socket or
    directory, nothing under /proc, /sys or /dev), at most ``limit`` bytes, UTF-8 (a BOM is
    accepted). Opened non-blocking, so a FIFO cannot hang the reader. ``path`` may also be a
    resource of the installed package (anything with ``read_bytes()``). Any failure raises
    ``error`` with one line naming ``what`` and ``name`` (default: the path), never quoting the
    file's contents."""
    name = str(path) if name is None else name
    if not isinstance(path, (str, os.PathLike)):  # a resource of the installed package
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise error(f"cannot read {what} {name}: {exc.strerror or exc}") from None
    else:
        data = _read_regular(path, name, what, limit, error)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{what} {name} is not UTF-8 text (byte {exc.start}); save it as UTF-8") from None


def _read_regular(path, name: str, what: str, limit: int, error) -> bytes:
    try:
        real = os.path.realpath(path)
    except (OSError, ValueError) as exc:
        raise error(f"cannot read {what} {name}: {exc}") from None
    for root in PSEUDO_ROOTS:
        if real == root or real.startswith(root + os.sep):
            raise error(f"{what} {name} is under {root}, not a data file: a {what} must be a regular file")
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
    except FileNotFoundError:
        raise error(f"{what} {name} not found") from None
    except (OSError, ValueError) as exc:
        raise error(f"cannot open {what} {name}: {getattr(exc, 'strerror', None) or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = (
                "a directory"
                if stat.S_ISDIR(st.st_mode)
                else "a FIFO"
                if stat.S_ISFIFO(st.st_mode)
                else "a device"
                if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)
                else "a socket"
                if stat.S_ISSOCK(st.st_mode)
                else "not a regular file"
            )
            raise error(f"{what} {name} is {kind}: a {what} must be a regular file")
        if st.st_size > limit:
            raise error(f"{what} {name} is {st.st_size} bytes: at most {limit} bytes are allowed")
        with os.fdopen(fd, "rb", closefd=True) as fh:
            fd = -1
            data = fh.read(limit + 1)
    except OSError as exc:
        raise error(f"cannot read {what} {name}: {exc.strerror or exc}") from None
    finally:
        if fd >= 0:
            os.close(fd)
    if len(data) > limit:
        raise error(f"{what} {name} is larger than {limit} bytes (the limit)")
    return data
