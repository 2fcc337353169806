"""The ``explorer`` command line run from a test: in this process (fast: no imports) or in a
subprocess, and the checks every user error shares (one line, status 2, no traceback)."""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
import types


def default_sigint() -> None:
    """``preexec_fn`` of a child that a test stops with SIGINT: SIGINT at its default there,
    whatever this process inherited. A suite started in the background (``cmd &`` in a script)
    ignores SIGINT, and so do its pytest-xdist workers; a child inherits an ignored signal across
    exec, and Python then installs no KeyboardInterrupt handler, so the child would ignore the
    test's Ctrl-C."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def run_explorer(*args, cwd=None, timeout=300, subprocess_=False):
    """``explorer ARGS`` in this process (fast: no imports), or in a subprocess; a
    CompletedProcess-like result (returncode, stdout, stderr)."""
    if subprocess_:
        return subprocess.run(
            [sys.executable, "-m", "explorer.cli", *map(str, args)],
            capture_output=True,
            text=True,
            cwd=cwd,
            timeout=timeout,
        )
    from explorer.cli import main

    out, err = io.StringIO(), io.StringIO()
    old = os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main([str(a) for a in args])
            except SystemExit as exc:
                code = exc.code
    finally:
        os.chdir(old)
    return types.SimpleNamespace(returncode=code, stdout=out.getvalue(), stderr=err.getvalue())


def run_cli(*args, cwd=None):
    """``python -m explorer.cli ARGS`` in a subprocess (a fresh process, as a user runs it)."""
    return subprocess.run(
        [sys.executable, "-m", "explorer.cli", *map(str, args)], capture_output=True, text=True, cwd=cwd
    )


def cli_json(capsys, argv):
    """``explorer ARGV`` in this process, status 0, its standard output read as JSON."""
    from explorer.cli.commands import main

    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def one_line_user_error(res, *fragments):
    """A user error: status 2, no traceback, one line on stderr holding every fragment."""
    assert res.returncode == 2, (res.returncode, res.stderr[-2000:])
    assert "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]
