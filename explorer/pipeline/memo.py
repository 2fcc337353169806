"""The optimiser's result and the report, cached by content hash like the simulations: a rerun with
nothing changed reads them back instead of recomputing them.

* The optimiser's result is a function of the study (its content hash: every value and the
  benders' data) and of the code: its key is the hash of both, and the result is kept as
  ``cache/memo/optimise-<key>.pkl`` (a pickle of the :class:`explorer.analysis.optimise.OptimiseResult`,
  written atomically). Unpickling runs code, and an output directory may come from anywhere (a
  colleague's results, an archive): the file is signed with an HMAC-SHA256 under a key private to
  this user (``~/.cache/explorer/memo.key``, mode 0600, made on first use) and is loaded only when
  the signature matches; a file that is foreign, truncated or unsigned is recomputed and
  overwritten. Without a writable key location nothing is cached (the optimiser reruns).
* The report is a function of the study, the code and the run's outputs: its key hashes the
  study, the code and every output file the run wrote before the report (tables, JSON); the key
  and the report's own sha256 are kept in ``cache/memo/report.json``, and when both match the
  report on disk is the report of this run and is not rewritten.

* The closed loop's surrogate of each round (:func:`surrogate_memo`) is a function of the round's
  training data, the code and scikit-learn's version: kept as ``cache/memo/surrogate-<key>.pkl``,
  signed as the optimiser's result is.

All live in ``cache/memo/``, apart from the simulation records of ``cache/*.json``.

"The code" is every Python source file of the package (:func:`package_code_hash`), so an edit
anywhere invalidates both.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import pickle
import secrets
from functools import lru_cache
from pathlib import Path

from explorer.core.io import write_bytes_atomic, write_text_atomic
from explorer.core.version import __version__

__all__ = [
    "package_code_hash",
    "cached_optimise",
    "cached_report",
    "optimise_key",
    "report_key",
    "surrogate_memo",
    "MEMO_DIR",
]

#: where the memoised results live, inside a run's cache directory
MEMO_DIR = "memo"


@lru_cache(maxsize=1)
def _signing_key() -> bytes | None:
    """This user's private key for signing memo pickles (made on first use), or None when there is
    no writable place for it (then nothing is memoised)."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "explorer"
    path = base / "memo.key"
    try:
        data = path.read_bytes()
        if len(data) == 32 and path.stat().st_mode & 0o077 == 0 and not path.is_symlink():
            return data
    except OSError:
        pass
    try:
        base.mkdir(parents=True, exist_ok=True, mode=0o700)
        key = secrets.token_bytes(32)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0), 0o600)
        with os.fdopen(fd, "wb") as fh:
            fh.write(key)
        os.chmod(path, 0o600)
        return key
    except OSError:
        return None


def _sign(key: bytes, data: bytes) -> bytes:
    return hmac.new(key, data, hashlib.sha256).digest()


@lru_cache(maxsize=1)
def package_code_hash() -> str:
    """sha256 of the package version and of every ``.py`` file of the package (name and bytes)."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256(__version__.encode())
    for f in sorted(root.rglob("*.py")):
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


#: sections of a study the optimiser never reads (explorer/analysis/optimise/ reads the stage, the design
#: space, the catalog, [constraints], [optimise] and, for its warnings, the requirements in force
#: with the tests they name): a change to one of these alone reads its result back. A section
#: not listed here (a new one) is part of the key, so the memo errs towards recomputing.
OPTIMISER_IGNORES = (
    "study",
    "ranking",
    "amplifier",
    "controller",
    "solver",
    "execution",
    "tolerances",
    "reference_designs",
    "tuning",
    "unknowns",
    "datasheet",
)


def optimise_key(study, objective=None) -> str:
    """Cache key of the optimiser's result on ``study``: every section it may read (all but
    :data:`OPTIMISER_IGNORES`), the benders' data, the code and the objective."""
    resolved = {k: v for k, v in study.resolved().items() if k not in OPTIMISER_IGNORES}
    benders = [[b.name, b.L_max, b.F_b_max, b.k_rb] for b in study.catalog]
    text = json.dumps(
        {
            "what": "optimise",
            "study": resolved,
            "benders": benders,
            "code": package_code_hash(),
            "objective": objective,
        },
        sort_keys=True,
        default=repr,
    )
    return hashlib.sha256(text.encode()).hexdigest()


def cached_optimise(study, cache_dir, optimise, objective=None):
    """``optimise(study)`` (or ``optimise(study, objective=...)``), read back from ``cache_dir`` when
    the same study and code were optimised before; the result is stored otherwise."""
    path = Path(cache_dir) / MEMO_DIR / f"optimise-{optimise_key(study, objective)[:32]}.pkl"
    if objective is None:
        return _signed_pickle(path, lambda: optimise(study))
    return _signed_pickle(path, lambda: optimise(study, objective=objective))


def _signed_pickle(path: Path, compute):
    """The object pickled at ``path`` when its signature is this user's, else ``compute()``,
    stored there signed (nothing stored without a signing key)."""
    key = _signing_key()
    if key is not None and path.is_file() and not path.is_symlink():
        blob = path.read_bytes()
        mac, data = blob[:32], blob[32:]
        if len(blob) > 32 and hmac.compare_digest(mac, _sign(key, data)):
            try:
                return pickle.loads(data)  # signed by this user's key: written by this tool, not planted
            except (pickle.UnpicklingError, AttributeError, ImportError, EOFError, TypeError, ValueError):
                pass  # written by another version of a library: recompute
    res = compute()
    if key is not None:
        data = pickle.dumps(res, protocol=pickle.HIGHEST_PROTOCOL)
        write_bytes_atomic(path, _sign(key, data) + data)
    return res


def surrogate_memo(cache_dir):
    """The closed loop's memo of its surrogate fits (:func:`explorer.analysis.search.run_search`'s
    ``memo``): ``memo(key, fit)`` reads back the fitted surrogate of a round whose training data
    hash to ``key`` (with this code and scikit-learn's version), else fits and stores it, so that a
    rerun or a resumed run does not refit what it fitted before (a fit is the same model either way:
    the loop is deterministic)."""
    import sklearn  # the surrogate's library: another version may fit another model

    folder = Path(cache_dir) / MEMO_DIR

    def memo(key: str, fit):
        full = hashlib.sha256(f"{key}|{package_code_hash()}|{sklearn.__version__}".encode()).hexdigest()
        return _signed_pickle(folder / f"surrogate-{full[:32]}.pkl", fit)

    return memo


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def report_key(res) -> str:
    """Cache key of a run's report: the study, the code and every output file written before it
    (name and content)."""
    h = hashlib.sha256(
        json.dumps(
            {"what": "report", "study": res.study.content_hash(), "code": package_code_hash()}, sort_keys=True
        ).encode()
    )
    for name, path in sorted((res.files or {}).items(), key=lambda kv: str(kv[0])):
        p = Path(path)
        if name == "report" or not p.is_file():
            continue
        h.update(str(name).encode())
        h.update(_sha256_file(p).encode())
    return h.hexdigest()


def cached_report(res, write_report) -> dict:
    """``write_report(res)`` (which returns ``{"report": path}``), unless ``out_dir/report.html`` is
    already the report of this study, code and outputs (``cache/report.json``)."""
    out = Path(res.out_dir)
    meta_path = out / "cache" / MEMO_DIR / "report.json"
    page = out / "report.html"
    key = report_key(res)
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
        if meta.get("key") == key and page.is_file() and meta.get("sha256") == _sha256_file(page):
            return {"report": page}
    except (OSError, ValueError):
        pass
    files = write_report(res)
    written = Path(files.get("report", page))
    write_text_atomic(meta_path, json.dumps({"key": key, "sha256": _sha256_file(written)}) + "\n")
    return files
