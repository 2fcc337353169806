"""The endpoints beside the page answer with the command line's JSON, value for value
(``GET /api/evaluate`` = ``explorer evaluate --json``, ``POST /api/simulate`` =
``explorer simulate --json``), and every bad input with a 4xx and the command line's one-line
message: never a traceback, never a 500."""

from __future__ import annotations

import json

import pytest
from helpers.server import PAPER, SMALL_STUDY

pytest.importorskip("dash")


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    from explorer.serve import make_service
    from explorer.serve.app import create_app

    service = make_service(PAPER, tmp_path_factory.mktemp("ws"))
    app = create_app(service)
    yield app.server.test_client()
    service.jobs.shutdown()


def _cli(capsys, argv) -> tuple[int, dict | str]:
    from explorer.cli.commands import main

    capsys.readouterr()
    code = main(argv)
    out = capsys.readouterr()
    return code, (json.loads(out.out) if code == 0 else out.err.strip())


@pytest.mark.parametrize(
    "query, argv",
    [
        (
            {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"},
            ["--Ar0", "0.1 mm^2", "--d", "1 mm", "--bender", "CMBR08"],
        ),
        (
            {"A_r0": "0.2", "d": "800um", "bender": "CMBR07", "x0": "60 um"},
            ["--Ar0", "0.2", "--d", "800um", "--bender", "CMBR07", "--x0", "60 um"],
        ),
        (  # out of the feasible region: the same violated constraints
            {"A_r0": "0.3 mm^2", "d": "0.45 mm", "bender": "CMBR03"},
            ["--Ar0", "0.3 mm^2", "--d", "0.45 mm", "--bender", "CMBR03"],
        ),
    ],
)
def test_evaluate_endpoint_equals_the_command_line(client, capsys, query, argv):
    code, want = _cli(capsys, ["evaluate", PAPER, *argv, "--json"])
    assert code == 0
    r = client.get("/api/evaluate", query_string=query)
    assert r.status_code == 200, r.get_data(as_text=True)
    assert r.get_json() == want


@pytest.mark.slow
def test_simulate_endpoint_equals_the_command_line(client, capsys):
    code, want = _cli(
        capsys,
        ["simulate", PAPER, "--Ar0", "0.1", "--d", "1", "--bender", "CMBR08", "--step", "0.5", "--json"],
    )
    assert code == 0
    r = client.post("/api/simulate", json={"A_r0": "0.1", "d": "1", "bender": "CMBR08", "step": "0.5"})
    assert r.status_code == 200, r.get_data(as_text=True)
    got = r.get_json()
    assert got.pop("wall_s") > 0 and want.pop("wall_s") > 0  # the run's own wall time
    assert got == want


# (endpoint, what is sent, the command line's arguments giving the same one-line message or None)
BAD = [
    ("evaluate", {"A_r0": "0.1 mm", "d": "1 mm", "bender": "CMBR08"}, ["--Ar0", "0.1 mm"]),  # wrong dimension
    ("evaluate", {"A_r0": "0.1 bar", "d": "1 mm", "bender": "CMBR08"}, ["--Ar0", "0.1 bar"]),
    ("evaluate", {"A_r0": "0.1 mm^2", "d": "1 kg", "bender": "CMBR08"}, ["--d", "1 kg"]),
    ("evaluate", {"A_r0": "nan", "d": "1 mm", "bender": "CMBR08"}, ["--Ar0", "nan"]),
    ("evaluate", {"A_r0": "0.1 mm^2", "d": "inf mm", "bender": "CMBR08"}, ["--d", "inf mm"]),
    ("evaluate", {"A_r0": "-0.1", "d": "1 mm", "bender": "CMBR08"}, ["--Ar0=-0.1"]),
    ("evaluate", {"A_r0": "0.1", "d": "-1 mm", "bender": "CMBR08"}, ["--d=-1 mm"]),
    ("evaluate", {"A_r0": "0", "d": "1", "bender": "CMBR08"}, ["--Ar0", "0"]),
    ("evaluate", {"A_r0": "1e300 mm^2", "d": "1 mm", "bender": "CMBR08"}, None),  # huge, with a unit
    ("evaluate", {"A_r0": "1e9", "d": "1 mm", "bender": "CMBR08"}, ["--Ar0", "1e9"]),  # huge, bare
    ("evaluate", {"A_r0": "0.1", "d": "1e-300 mm", "bender": "CMBR08"}, None),  # tiny, with a unit
    ("evaluate", {"A_r0": "0.1", "d": "1", "bender": "CMBR99"}, ["--bender", "CMBR99"]),  # unknown bender
    ("evaluate", {"A_r0": "0.1", "d": "1", "bender": "CMBR08", "x0": "-5 um"}, ["--x0=-5 um"]),
    ("evaluate", {"A_r0": "0.1", "d": "1", "bender": "CMBR08", "x0": "2 N"}, ["--x0", "2 N"]),
    ("evaluate", {"A_r0": "0.1 mm^2", "bender": "CMBR08"}, None),  # d missing
    ("evaluate", {"A_r0": "zero", "d": "1", "bender": "CMBR08"}, ["--Ar0", "zero"]),
    ("evaluate", {"A_r0": "0.1" * 60, "d": "1", "bender": "CMBR08"}, None),  # a long string
    ("simulate", b"{not json", None),  # malformed JSON
    ("simulate", [1, 2], None),  # JSON, not an object
    ("simulate", {"A_r0": "0.1", "d": "1", "bender": "CMBR08"}, None),  # no test
    (
        "simulate",
        {"A_r0": "0.1", "d": "1", "bender": "CMBR08", "step": "5 mm"},
        ["--step", "5 mm"],
    ),  # > stroke
    ("simulate", {"A_r0": "0.1", "d": "1", "bender": "CMBR08", "sine": "NaN"}, ["--sine", "NaN"]),
    ("simulate", {"A_r0": "0.1", "d": "1", "bender": "CMBR08", "step": "0.5", "tune": "yes"}, None),
    ("simulate", {"A_r0": 0.1, "d": 1, "bender": "CMBR08", "step": 0.5, "extra": 1}, None),  # unknown field
    ("simulate", {"A_r0": True, "d": 1, "bender": "CMBR08", "step": 0.5}, None),  # a boolean
    ("runs", {"study": "[study\nname = 'x'"}, None),  # a study with a TOML syntax error
    ("runs", {"study": "[nosuchsection]\na = 1\n"}, None),  # an unknown section
    ("runs", {"study": SMALL_STUDY.replace("top_k = 1", 'top_k = "many"')}, None),  # a bad value
    ("runs", {"study": 42}, None),
    ("runs", b"\xff\xfe", None),  # not JSON
    ("run", "no-such-run", None),  # GET /api/runs/<unknown>: 404
    ("nowhere", None, None),  # an unknown endpoint: 404
]


def _send(client, endpoint, payload):
    if endpoint == "evaluate":
        return client.get("/api/evaluate", query_string=payload)
    if endpoint == "run":
        return client.get(f"/api/runs/{payload}")
    if endpoint == "nowhere":
        return client.get("/api/nowhere")
    url = {"simulate": "/api/simulate", "runs": "/api/runs"}[endpoint]
    if isinstance(payload, bytes):
        return client.post(url, data=payload, content_type="application/json")
    return client.post(url, json=payload)


@pytest.mark.parametrize(
    "endpoint, payload, argv", BAD, ids=[f"{e}-{i}" for i, (e, _p, _a) in enumerate(BAD)]
)
def test_bad_input_is_a_4xx_with_one_line(client, capsys, endpoint, payload, argv):
    r = _send(client, endpoint, payload)
    text = r.get_data(as_text=True)
    assert 400 <= r.status_code < 500, (r.status_code, text)
    body = r.get_json()
    msg = body["error"]
    assert msg and "\n" not in msg and "Traceback" not in text and 'File "' not in text
    if argv is not None:  # the command line's message for the same value
        base = {"evaluate": ["evaluate", PAPER], "simulate": ["simulate", PAPER]}[endpoint]
        given = dict(zip(argv[0::2], argv[1::2])) if "=" not in argv[0] else dict([argv[0].split("=", 1)])
        full = {"--Ar0": "0.1", "--d": "1", "--bender": "CMBR08", **given}
        if endpoint == "simulate" and "--step" not in full and "--sine" not in full:
            full["--step"] = "0.5"
        args = [*base, *[x for kv in full.items() for x in (f"{kv[0]}={kv[1]}",)], "--json"]
        with pytest.raises(SystemExit) if _argparse_refuses(args) else _nothing():
            code, err = _cli(capsys, args)
            assert code != 0
            assert msg in err, (msg, err)
        if _argparse_refuses(args):
            err = capsys.readouterr().err
            assert msg in err, (msg, err)


def _argparse_refuses(args) -> bool:
    """argparse refuses a value its type cannot read (status 2, "argument --X: MSG")."""
    import contextlib
    import io

    from explorer.cli.commands import build_parser

    with contextlib.redirect_stderr(io.StringIO()):
        try:
            build_parser([args[0]]).parse_args(args)
        except SystemExit:
            return True
    return False


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_a_study_posted_is_queued_and_reported(client):
    r = client.post("/api/runs", json={"study": SMALL_STUDY})
    assert r.status_code == 202, r.get_data(as_text=True)
    job = r.get_json()
    assert job["status"] in ("queued", "running") and job["study"] == "small"
    r = client.get(f"/api/runs/{job['id']}")
    assert r.status_code == 200 and r.get_json()["id"] == job["id"]
    assert any(j["id"] == job["id"] for j in client.get("/api/runs").get_json())
