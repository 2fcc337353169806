"""Input fuzzing (issue 16, build item 10): hypothesis strategies for mutated study files and
command lines, and the checks every input must pass.

Shared by ``tests/inputs/test_study_fuzz.py`` and ``tests/cli/test_commands_fuzz.py`` (a bounded
number of examples in CI) and ``benchmarks/fuzz_inputs.py`` (a longer campaign). The contract checked: an input either
works or gives one line (``ExplorerError``) and a status from the documented set; never a
traceback, never a hang (each call has a time limit).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import signal
import tomllib

from hypothesis import strategies as st

from explorer.core import errors

from .paths import PAPER

BASE = tomllib.loads(PAPER.read_text(encoding="utf-8"))

#: the documented exit statuses (README "Exit statuses"; explorer/core/errors.py), Ctrl-C's aside
EXIT_STATUSES = {getattr(errors, n) for n in dir(errors) if n.startswith("EXIT_") and n != "EXIT_INTERRUPTED"}

#: values of the adversarial reliability run and their neighbours (the issue's defects)
NASTY_STRINGS = [
    "7 mm / 0",
    "(7 mm",
    "10**400 mm",
    "9**9**9 g",
    "1e400 mm",
    "nan mm",
    "inf bar",
    "-1 mm",
    "0 mm",
    "1e-300 mm",
    "1e300 m/s",
    "10000 N*s/m",
    "1e-9 mm^2",
    "1 s",
    "1e-12 s",
    "7 bar",
    "7",
    "mm",
    "",
    " ",
    "<= 7e",
    "<= .",
    "<= +-",
    "<= nan",
    ">= 1e400",
    "<= 7",
    "not a url",
    "tcp://",
    "tcp://127.0.0.1:1",
    "paper\n",
    "x" * 300,
    "../../evil",
    "/etc/passwd",
    "/proc/self/environ",
    "/dev/zero",
    "CMBR99",
    "CMBR08",
    "all",
    "fail-safe",
    "minimum",
    "loky",
    "dask",
    "serial",
    "lin",
    "log",
    "\ufeff",
    "\x00",
    "é" * 50,
    "0.1 mm^2",
    "1 mm",
    "50 Hz",
    "1e9 Hz",
    "1e-6 Hz",
    "stroke_margin",
    "min_qvr",
]
UNITS = [
    "mm",
    "m",
    "um",
    "mm^2",
    "bar",
    "Pa",
    "g",
    "kg",
    "N*s/m",
    "m/s",
    "Hz",
    "s",
    "ms",
    "deg",
    "L/min",
    "kg/m^3",
    "1/s",
    "V",
    "N/um",
    "",
    "furlong",
    "mm^99",
    "mm/0",
]

#: keys of the study file format, so that mutations hit real fields most of the time
KEYS = {
    "study": ["name", "description"],
    "main_stage": [
        "spool_diameter",
        "spool_end_area",
        "slot_width",
        "max_stroke",
        "max_velocity",
        "mass",
        "damping",
        "radial_clearance",
        "flow_angle",
        "dead_volume",
    ],
    "operating_point": ["supply_pressure", "tank_pressure"],
    "oil": ["density", "discharge_coefficient", "bulk_modulus", "air_fraction"],
    "design_space": ["A_r0", "d", "x0", "benders", "catalog"],
    "constraints": ["fail_safe", "fail_safe_factor"],
    "ranking": ["top_k", "keep"],
    "tests": ["steps", "sines", "sine_amplitude"],
    "requirements": ["rise_time_ms", "overshoot_pct", "q_null_lpm", "phase_lag_deg_at_50Hz"],
    "execution": ["backend", "jobs", "scheduler", "min_parallel"],
    "solver": ["output_step", "rtol", "atol", "max_step"],
    "optimise": ["objective", "points", "requirements"],
}

_numbers = st.one_of(
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.sampled_from([0, 1, -1, 2, 10**7, 2**63 - 1, 999000, 333]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e-300, 1e300, 0.0, -0.0]),
)
_quantities = st.builds(lambda x, u: f"{x} {u}".strip(), _numbers, st.sampled_from(UNITS))
_scalars = st.one_of(
    st.sampled_from(NASTY_STRINGS),
    _quantities,
    _numbers,
    st.booleans(),
    st.text(max_size=20),
)
_values = st.one_of(
    _scalars,
    st.lists(_scalars, max_size=4),
    st.dictionaries(
        st.sampled_from(["min", "max", "n", "scale", "qvr_max", "benders", "x"]), _scalars, max_size=4
    ),
)


def _set(doc, section, key, value):
    tab = doc.setdefault(section, {})
    if isinstance(tab, dict):
        tab[key] = value
    else:
        doc[section] = {key: value}


@st.composite
def mutated_study(draw) -> str:
    """A TOML study text: the paper's study with a few fields replaced, removed or added, and
    sometimes a damaged text (BOM, deep nesting, truncation)."""
    doc = json.loads(json.dumps(BASE))
    for _ in range(draw(st.integers(min_value=1, max_value=4))):
        op = draw(st.sampled_from(["set", "set", "set", "delete", "unknown"]))
        section = draw(st.sampled_from(sorted(KEYS)))
        if op == "set":
            key = draw(st.sampled_from(KEYS[section]))
            _set(doc, section, key, draw(_values))
        elif op == "delete":
            if isinstance(doc.get(section), dict) and doc[section]:
                doc[section].pop(draw(st.sampled_from(sorted(doc[section]))), None)
            else:
                doc.pop(section, None)
        else:
            _set(
                doc, section, draw(st.sampled_from(["spool_diamter", "V_max_v", "x", "nme"])), draw(_scalars)
            )
    text = dumps_toml(doc)
    damage = draw(st.sampled_from(["none"] * 6 + ["bom", "deep", "truncate", "garbage"]))
    if damage == "bom":
        text = "\ufeff" + text
    elif damage == "deep":
        depth = draw(st.sampled_from([50, 2000, 10000]))
        text += "\n[zz_deep]\nv = " + "[" * depth + "]" * depth + "\n"
    elif damage == "truncate":
        text = text[: draw(st.integers(min_value=0, max_value=len(text)))]
    elif damage == "garbage":
        text += draw(st.text(max_size=40))
    return text


_arg_values = st.one_of(
    st.sampled_from(
        [
            "nan",
            "inf",
            "-inf",
            "1e-300",
            "1e300",
            "1e9",
            "1e-6",
            "0",
            "-1",
            "",
            "abc",
            "0.1",
            "1.0",
            "0.5",
            "50",
            "100",
            "CMBR08",
            "CMBR99",
            "1e400",
            "0.01",
        ]
    ),
    st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6).map(repr),
)


@st.composite
def cli_args(draw, study: str, out_dir: str) -> list[str]:
    """A command line of ``evaluate``/``simulate``/``catalog``/``optimise`` with generated options.

    Kept to the commands that answer in about a second; ``run`` is exercised by the campaign in
    benchmarks/fuzz_inputs.py.
    """
    cmd = draw(st.sampled_from(["evaluate", "simulate", "catalog", "optimise"]))
    argv = [cmd]
    if cmd in ("evaluate", "simulate"):
        argv.append(study)
        opts = {"--Ar0": "0.1", "--d": "1.0", "--bender": "CMBR08"}
        extra = ["--x0", "--amplitude"] + (["--step", "--sine", "--plot"] if cmd == "simulate" else [])
        for name in draw(st.lists(st.sampled_from(extra), max_size=2, unique=True)):
            opts[name] = draw(_arg_values)
        for name in draw(st.lists(st.sampled_from(sorted(opts)), max_size=2, unique=True)):
            opts[name] = draw(_arg_values)
        if cmd == "simulate" and "--step" not in opts and "--sine" not in opts:
            opts["--step"] = draw(st.sampled_from(["0.5", "1", "0.01", "nan", "1e9"]))
        if "--plot" in opts:
            opts["--plot"] = draw(st.sampled_from([out_dir, f"{out_dir}/p.html", "/proc/x.html"]))
        for k, v in opts.items():
            argv += [k, v]
        if draw(st.booleans()):
            argv.append("--json")
    elif cmd == "catalog":
        if draw(st.booleans()):
            argv += [
                "--catalog",
                draw(
                    st.sampled_from(
                        ["/etc/passwd", "/proc/self/environ", "/dev/zero", out_dir, "no/such.csv"]
                    )
                ),
            ]
    else:
        argv.append(study)
        argv += ["--out", draw(st.sampled_from([out_dir, f"{out_dir}/o", "/proc/nope"]))]
    return argv


# --- a TOML writer for the mutated documents (tomllib reads, the standard library writes none) ---


def _toml_value(v, depth=0) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a TOML basic string
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x, depth + 1) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x, depth + 1)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def dumps_toml(doc: dict) -> str:
    lines = []
    for name, tab in doc.items():
        if not isinstance(tab, dict):
            lines.insert(0, f"{json.dumps(name)} = {_toml_value(tab)}")
            continue
        lines.append(f"[{json.dumps(name)}]")
        for k, v in tab.items():
            lines.append(f"{json.dumps(k)} = {_toml_value(v)}")
    return "\n".join(lines) + "\n"


# --- running one input under the contract ---------------------------------------------------


class Hang(Exception):
    """A call did not return within its time limit."""


@contextlib.contextmanager
def time_limit(seconds: float):
    """Raise :class:`Hang` in the main thread after ``seconds`` (SIGALRM; POSIX)."""

    def on_alarm(signum, frame):
        raise Hang(f"no answer within {seconds} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def check_load(path, seconds: float = 20.0):
    """Load a study under the contract: a Study, or an ExplorerError of one line."""
    import explorer

    with time_limit(seconds):
        try:
            return explorer.load_study(path)
        except explorer.ExplorerError as exc:
            msg = str(exc)
            assert msg and "\n" not in msg and len(msg) < 2000, repr(msg)
            assert "Traceback" not in msg
            return exc


def check_cli(argv, seconds: float = 60.0) -> tuple[int, str, str]:
    """Run ``explorer argv`` in this process under the contract: a documented status, one line
    on stderr for an error, no traceback. Returns (status, stdout, stderr)."""
    from explorer.cli import main

    out, err = io.StringIO(), io.StringIO()
    with time_limit(seconds), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(argv)
        except SystemExit as exc:  # argparse: usage error (2) or --help (0)
            status = exc.code if isinstance(exc.code, int) else 2
    assert status in EXIT_STATUSES, (argv, status, err.getvalue()[-2000:])
    assert "Traceback" not in err.getvalue(), (argv, err.getvalue()[-2000:])
    if status == 2:
        lines = [ln for ln in err.getvalue().splitlines() if ln.strip()]
        assert lines and (len(lines) == 1 or lines[0].startswith("usage:")), (argv, err.getvalue())
    return status, out.getvalue(), err.getvalue()
