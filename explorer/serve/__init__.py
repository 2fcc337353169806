"""``explorer serve``: the live design explorer and study service in the browser (Dash).

Needs the optional extra ``pip install ".[serve]"`` (dash); nothing else in the package imports
dash. :func:`serve` binds 127.0.0.1 unless told otherwise (then it warns: there is no
authentication), holds the lock of the workspace's live cache, and stops on Ctrl-C with its
jobs within seconds. The page and the endpoints are :mod:`explorer.serve.app`; what they compute
is :mod:`explorer.serve.service` (the simplified model, the yield, the maps),
:mod:`explorer.serve.simulations` (the full model, cached as explorer run caches) and
:mod:`explorer.serve.jobs` (study runs in child processes).
"""

from __future__ import annotations

import sys
import threading
from pathlib import Path

__all__ = ["serve", "make_service", "LOCAL_HOSTS", "host_warning", "DEFAULT_PORT", "DEFAULT_HOST"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8050
LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")


def host_warning(host: str) -> str | None:
    """The warning printed when the server listens beyond this machine; None on loopback."""
    if host in LOCAL_HOSTS or host.startswith("127."):
        return None
    return (
        f"explorer serve: warning: listening on {host}: there is no authentication; anyone who can "
        "reach this port can read the results and run studies on this machine"
    )


def make_service(source=None, workspace="results/serve", *, backend=None, jobs=None, scheduler=None):
    """The :class:`explorer.serve.service.Service` of a study file, a results directory (read-only)
    or the paper's study (``source`` None)."""
    from explorer.serve.service import Service, StudySource

    src = StudySource(source)
    svc = Service(src, Path(workspace), backend=backend, jobs=jobs, scheduler=scheduler)
    if src.read_only:
        svc.jobs.add_existing(src.results_dir, src.study.name)
    return svc


def _warm(service) -> None:
    """Compile the yield's loop and the full model in the background (numba), so that the first
    change of the panel and the first Simulate do not wait for it."""
    try:
        study = service.study
        b = next(iter(study.benders))
        service.live(study, 0.1e-6, 1e-3, b.name, None)
        import explorer
        from explorer.physics.transient import StepTest

        explorer.simulate(
            study,
            {"A_r0": 0.1e-6, "d": 1e-3, "bender": b.name},
            StepTest(step=1e-4, hold_time=2e-3, zero_time=1e-3),
        )
    except Exception:  # warming is an optimisation only
        pass


def _QuietHandler(base):
    """Werkzeug's request handler without a log line per request (the page polls)."""

    class Quiet(base):
        def log_request(self, *args, **kw):
            pass

    return Quiet


def serve(
    source=None,
    *,
    host=DEFAULT_HOST,
    port=DEFAULT_PORT,
    workspace="results/serve",
    backend=None,
    jobs=None,
    scheduler=None,
    ready=None,
) -> int:
    """Run the server until Ctrl-C (or ``SIGTERM``); returns the exit status. ``ready(url)`` is
    called once it listens."""
    from werkzeug.serving import WSGIRequestHandler, make_server

    from explorer.core.outdir import OutputLock
    from explorer.serve.app import create_app
    from explorer.serve.simulations import LIVE_DIR

    service = make_service(source, workspace, backend=backend, jobs=jobs, scheduler=scheduler)
    warning = host_warning(host)
    if warning:
        print(warning, file=sys.stderr, flush=True)
    lock = OutputLock(Path(workspace) / LIVE_DIR, command="explorer serve", what="--workspace")
    lock.acquire()
    server = None
    try:
        app = create_app(service)
        try:
            server = make_server(
                host, port, app.server, threaded=True, request_handler=_QuietHandler(WSGIRequestHandler)
            )
        except OSError as exc:
            from explorer.core.errors import ExplorerError

            raise ExplorerError(
                f"--host {host} --port {port}: cannot listen there ({exc.strerror or exc})"
            ) from None
        threading.Thread(target=_warm, args=(service,), daemon=True).start()
        url = f"http://{host if ':' not in host else '[' + host + ']'}:{server.server_port}/"
        print(f"explorer serve: {service.study.source} on {url} (Ctrl-C stops)", file=sys.stderr, flush=True)
        if ready is not None:
            ready(url)
        try:
            server.serve_forever(poll_interval=0.2)  # werkzeug's returns on Ctrl-C
        except KeyboardInterrupt:
            pass
        print("explorer serve: stopping (the running job is ended)", file=sys.stderr, flush=True)
    finally:
        service.jobs.shutdown()
        if server is not None:
            server.server_close()
        lock.release()
    return 0
