"""``explorer serve [STUDY | RESULTS_DIR] [--host 127.0.0.1] [--port 8050]``: the live design
explorer in the browser (:mod:`explorer.serve`; needs ``pip install ".[serve]"``)."""

from __future__ import annotations

import importlib.util
import signal

from explorer.core.errors import ExplorerError

DEFAULT_HOST = "127.0.0.1"  # as explorer.serve: this module does not import it (an entry sibling)


def add_arguments(p) -> None:
    p.add_argument(
        "study",
        nargs="?",
        help="study file (TOML) or a results directory of explorer run (read-only); default: the paper's study",
    )
    p.add_argument(
        "--host",
        default=DEFAULT_HOST,
        help="address to listen on (default 127.0.0.1: this machine only; any other prints a warning: no authentication)",
    )
    p.add_argument("--port", type=int, default=8050, help="port (default 8050; 0: any free port)")
    p.add_argument(
        "--workspace",
        default="results/serve",
        help="folder of the live cache and the runs started from the page (default results/serve)",
    )
    p.add_argument("--jobs", type=int, help="parallel simulations of a run (default: the study's)")
    p.add_argument(
        "--backend",
        choices=("loky", "serial", "dask"),
        help="where a run's simulations run (default: the study's)",
    )
    p.add_argument(
        "--scheduler", help="dask scheduler of the runs, or 'from-study' (as explorer run --scheduler)"
    )


def run(args) -> int:
    if not 0 <= args.port <= 65535:
        raise ExplorerError(f"--port {args.port}: a port is 0-65535")
    if importlib.util.find_spec("dash") is None:
        raise ExplorerError('explorer serve needs dash: pip install ".[serve]"')
    # SIGTERM stops the server as Ctrl-C does (its jobs are ended, the workspace lock released)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    serve = importlib.import_module("explorer.serve").serve
    backend = "dask" if args.scheduler and not args.backend else args.backend
    return serve(
        args.study,
        host=args.host,
        port=args.port,
        workspace=args.workspace,
        backend=backend,
        jobs=args.jobs,
        scheduler=args.scheduler,
    )
