"""The on-disk results of a run: ``cache/<key>.json`` (metrics) and ``histories/<key>.npz`` (time
histories), written atomically the moment each simulation finishes, so that a rerun recomputes
nothing unchanged and a run killed at any point resumes without redoing finished work.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from explorer.core.io import write_bytes_atomic, write_text_atomic

__all__ = ["Cache", "load_history"]


def load_history(path, columns=None):
    """A stored time history (``histories/<key>.npz``) as a pandas DataFrame: every column, or
    only ``columns`` (names; the others are not read). KeyError for a column it lacks."""
    with np.load(path, allow_pickle=False) as data:
        return pd.DataFrame({name: data[name] for name in (data.files if columns is None else columns)})


class Cache:
    """On-disk results: ``cache/<key>.json`` (metrics) and ``histories/<key>.npz`` (time history,
    read with :func:`load_history`)."""

    def __init__(self, out_dir: Path):
        self.dir = Path(out_dir) / "cache"
        self.hist = Path(out_dir) / "histories"
        # temporary files of a run that was killed mid-write are never read; they are removed
        # by the run that holds the directory's lock (explorer.core.outdir.OutputLock), not here: a
        # second run's Cache must not delete the first run's half-written files
        self.puts = 0  # records written by this object: the simulations this run computed

    def path(self, key: str) -> Path:
        return self.dir / f"{key}.json"

    def has(self, key: str) -> bool:
        return self.path(key).is_file()

    def get(self, key: str) -> dict | None:
        p = self.path(key)
        try:
            return json.loads(p.read_text())
        except FileNotFoundError:
            return None
        except (json.JSONDecodeError, OSError):
            return None  # unreadable: recompute (writes are atomic, so only a foreign file gets here)

    def put(self, key: str, rec: dict, meta: dict) -> dict:
        """Store one result (the history, then its record); return the record as stored."""
        hist = rec.pop("history", None)
        if hist is not None:  # a history that travelled back as bytes
            write_bytes_atomic(self.hist / f"{key}.npz", hist)
            rec["history_file"] = f"histories/{key}.npz"
        text = json.dumps({**rec, **meta}, indent=1, default=str, allow_nan=True)
        write_text_atomic(self.path(key), text)
        self.puts += 1
        return json.loads(text)
