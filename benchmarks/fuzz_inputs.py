"""Longer fuzz campaign of the inputs (issue 16, build item 10): random mutated study files and
command lines, many more than CI runs (tests/inputs/test_study_fuzz.py,
tests/cli/test_commands_fuzz.py), with the same contract: one line and a documented exit status,
or a result; never a traceback, never a hang.

    python benchmarks/fuzz_inputs.py [--studies 2000] [--cli 300] [--runs 20] [--seed N]

``--runs`` mutated studies also go through ``explorer run --no-confirm`` in a subprocess (a
fresh process, a hard time limit, the exit status checked). Prints counts per outcome and the
first failures (with the input) and exits 1 if any input broke the contract.
"""

from __future__ import annotations

import argparse
import collections
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

from helpers.fuzzing import EXIT_STATUSES, PAPER, check_cli, check_load, cli_args, mutated_study  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import explorer  # noqa: E402


def campaign(n_studies: int, n_cli: int, n_runs: int, seed: int | None) -> int:
    outcomes: collections.Counter = collections.Counter()
    failures: list[str] = []
    runs_left = [n_runs]
    tmp = Path(tempfile.mkdtemp(prefix="explorer-fuzz-"))

    def fail(kind, what):
        outcomes[f"FAIL {kind}"] += 1
        if len(failures) < 10:
            failures.append(f"{kind}: {what}\n{traceback.format_exc(limit=3)}")

    common = dict(deadline=None, database=None, derandomize=False, suppress_health_check=list(HealthCheck))

    @settings(max_examples=n_studies, **common)
    @given(text=mutated_study())
    def studies(text):
        p = tmp / "fuzz.toml"
        p.write_text(text, encoding="utf-8", errors="surrogatepass")
        try:
            got = check_load(p)
        except Exception:  # noqa: BLE001 - a broken contract is what the campaign counts
            fail("load", repr(text[:300]))
            return
        if not isinstance(got, explorer.Study):
            outcomes["study refused (one line)"] += 1
            return
        outcomes["study loaded"] += 1
        try:
            status, _, _ = check_cli(
                [
                    "evaluate",
                    str(p),
                    "--Ar0",
                    "0.1",
                    "--d",
                    "1.0",
                    "--bender",
                    got.benders.names[0],
                    "--json",
                ],
                seconds=60,
            )
            outcomes[f"evaluate status {status}"] += 1
        except Exception:  # noqa: BLE001
            fail("evaluate", repr(text[:300]))
        if runs_left[0] > 0:
            runs_left[0] -= 1
            try:
                res = subprocess.run(
                    [
                        sys.executable,
                        "-m",
                        "explorer.cli",
                        "run",
                        str(p),
                        "--out",
                        str(tmp / "out"),
                        "--no-confirm",
                    ],
                    capture_output=True,
                    text=True,
                    timeout=300,
                )
                assert res.returncode in EXIT_STATUSES and "Traceback" not in res.stderr, res.stderr[-1500:]
                outcomes[f"run status {res.returncode}"] += 1
            except Exception:  # noqa: BLE001
                fail("run", repr(text[:300]))

    @settings(max_examples=n_cli, **common)
    @given(data=st.data())
    def command_lines(data):
        argv = data.draw(cli_args(str(PAPER), str(tmp)))
        try:
            status, _, _ = check_cli(argv, seconds=120)
            outcomes[f"{argv[0]} status {status}"] += 1
        except Exception:  # noqa: BLE001
            fail("cli", repr(argv))

    t0 = time.perf_counter()
    if seed is not None:
        from hypothesis import seed as hseed

        studies, command_lines = hseed(seed)(studies), hseed(seed)(command_lines)
    studies()
    command_lines()
    wall = time.perf_counter() - t0
    print(f"fuzz campaign: {n_studies} studies, {n_cli} command lines, {n_runs} runs in {wall:.1f} s")
    for k, v in sorted(outcomes.items()):
        print(f"  {k:<34} {v}")
    for f in failures:
        print("----\n" + f)
    return 1 if any(k.startswith("FAIL") for k in outcomes) else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--studies", type=int, default=2000)
    ap.add_argument("--cli", type=int, default=300)
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--seed", type=int)
    a = ap.parse_args()
    return campaign(a.studies, a.cli, a.runs, a.seed)


if __name__ == "__main__":
    sys.exit(main())
