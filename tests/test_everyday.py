"""Issue 15, everyday use: the Pareto plot drawn along the front, the x_max map against the
stroke a bender leaves, the report's weight, units on the command line and in the API, exit
statuses, comparing designs, fast reruns (one test per item; the browser checks are in
tests/test_browser_report.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("plotly")

from explorer.plots import pareto  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


# ---- item 7: the Pareto plot along the front ---------------------------------------------------


def test_pareto_front_is_drawn_in_order_along_the_front_with_dominated_points_apart():
    """An optimiser's per-bender table rises then falls (more pilot flow, less margin past the
    best point): the line joins the rising branch in qvr order, the falling branch is markers."""
    import pandas as pd

    q = [1.30, 1.18, 1.25, 1.35, 1.20]
    m = [18.0, 2.0, 19.0, 17.0, 16.0]
    df = pd.DataFrame(
        {"bender": "CMBR08", "qvr_max_lpm": q, "stroke_margin_um": m, "d_mm": 0.8, "A_r0_mm2": 0.1}
    )
    fig = pareto.pareto_figure(pareto=df)
    line = [t for t in fig.data if "lines" in t.mode]
    assert len(line) == 1
    assert list(line[0].y) == [1.18, 1.20, 1.25] and list(line[0].x) == [2.0, 16.0, 19.0]
    dots = [t for t in fig.data if t.mode == "markers"]
    assert sorted(dots[0].x) == [17.0, 18.0] and dots[0].legendgroup == "CMBR08"


def test_front_order_is_the_non_dominated_set():
    rng = np.random.default_rng(1)
    q, m = rng.random(300), rng.random(300)
    on, off = pareto.front_order(q, m)
    # brute force: a point is dominated when another has no more flow and more margin (or less
    # flow and no less margin)
    dominated = {
        i
        for i in range(300)
        for j in range(300)
        if (q[j] <= q[i] and m[j] > m[i]) or (q[j] < q[i] and m[j] >= m[i])
    }
    assert set(on) == set(range(300)) - dominated and set(off) == dominated
    assert np.all(np.diff(q[on]) > 0) and np.all(np.diff(m[on]) > 0)


# ---- items 2, 3: the command line takes quantities; simulate --sine takes the study's amplitude --

PAPER = str(ROOT / "studies" / "paper.toml")


def _cli_json(capsys, argv):
    import json

    from explorer.cli.commands import main

    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_cli_options_take_quantities_with_units(capsys):
    """Item 3: --Ar0 "0.2 mm^2" and --d 800um are the bare 0.2 and 0.8 (the documented mm², mm)."""
    base = ["evaluate", PAPER, "--bender", "CMBR08", "--json"]
    with_units = _cli_json(capsys, base + ["--Ar0", "0.2 mm^2", "--d", "800um", "--x0", "40 um"])
    bare = _cli_json(capsys, base + ["--Ar0", "0.2", "--d", "0.8", "--x0", "0.04"])
    assert with_units.keys() == bare.keys()
    for k, v in bare.items():
        assert with_units[k] == (pytest.approx(v, rel=1e-9) if isinstance(v, float) else v), k
    assert with_units["A_r0_mm2"] == pytest.approx(0.2) and with_units["d_mm"] == pytest.approx(0.8)
    assert with_units["x0_mm"] == pytest.approx(0.04)
    si = _cli_json(capsys, base + ["--Ar0", "2e-7 m^2", "--d", "0.001 m"])
    assert si["A_r0_mm2"] == pytest.approx(0.2) and si["d_mm"] == pytest.approx(1.0)


@pytest.mark.parametrize(
    "option, value, unit", [("--Ar0", "2e-7", "mm^2"), ("--d", "1e-5", "mm"), ("--Ar0", "5e5", "mm^2")]
)
def test_cli_refuses_an_implausible_bare_number_naming_the_unit(capsys, option, value, unit):
    """Item 3: SI typed by mistake (2e-7 for mm²) is an error (status 2) naming the expected unit."""
    from explorer.cli.commands import main

    argv = ["evaluate", PAPER, "--Ar0", "0.1", "--d", "1", "--bender", "CMBR08"]
    argv[argv.index(option) + 1] = value
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"read in {unit}" in err and option in err and "Traceback" not in err


def test_cli_refuses_a_quantity_of_the_wrong_dimension(capsys):
    from explorer.cli.commands import main

    with pytest.raises(SystemExit) as exc:
        main(["evaluate", PAPER, "--Ar0", "0.2 mm", "--d", "1", "--bender", "CMBR08"])
    assert exc.value.code == 2 and "dimension" in capsys.readouterr().err


def test_simulate_sine_takes_the_study_amplitude_unless_given(tmp_path, monkeypatch, capsys):
    """Item 2: no hidden 1 mm: the study's [tests] sine_amplitude, or --amplitude (with units)."""
    import re

    import explorer.physics.transient as sim  # the record explorer simulate prints runs it

    text = (ROOT / "studies" / "paper.toml").read_text(encoding="utf-8")
    text, n = re.subn(r"(?m)^sine_amplitude = .*$", 'sine_amplitude = "0.4 mm"', text)
    assert n == 1
    study = tmp_path / "s.toml"
    study.write_text(text, encoding="utf-8")
    import tomllib

    assert tomllib.loads(text)["tests"]["sine_amplitude"] == "0.4 mm"
    seen = []
    real = sim.simulate
    monkeypatch.setattr(sim, "simulate", lambda system, test: seen.append(test) or real(system, test))
    base = ["simulate", str(study), "--Ar0", "0.1", "--d", "1", "--bender", "CMBR08", "--json"]
    _cli_json(capsys, base + ["--sine", "50"])
    _cli_json(capsys, base + ["--sine", "0.05 kHz", "--amplitude", "300um"])
    assert seen[0].amplitude == pytest.approx(0.4e-3) and seen[0].frequency == pytest.approx(50)
    assert seen[1].amplitude == pytest.approx(0.3e-3) and seen[1].frequency == pytest.approx(50)


# ---- item 5: a valid study with no feasible design ----------------------------------------------


@pytest.fixture(scope="module")
def impossible(tmp_path_factory):
    """The paper's study with A_r0 below the smallest that gives an operating point (docs/model.md: p_r
    reaches p_T near 0.063 mm²): valid, and no design is feasible."""
    d = tmp_path_factory.mktemp("impossible")
    text = (ROOT / "studies" / "paper.toml").read_text(encoding="utf-8")
    import re

    text, n = re.subn(
        r"(?m)^A_r0 = \{[^}]*\}", 'A_r0 = { min = "0.02 mm^2", max = "0.06 mm^2", n = 21 }', text
    )
    assert n == 1
    path = d / "impossible.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_no_feasible_design_has_its_own_exit_status_and_says_why(impossible, tmp_path, capsys):
    import re

    from explorer.cli.commands import main
    from explorer.core.errors import (
        EXIT_NO_FEASIBLE_DESIGN,
        EXIT_OK,
        EXIT_SIMULATIONS_FAILED,
        EXIT_USER_ERROR,
    )

    assert EXIT_NO_FEASIBLE_DESIGN not in (EXIT_OK, EXIT_USER_ERROR, EXIT_SIMULATIONS_FAILED)
    assert main(["run", str(impossible), "--out", str(tmp_path / "run")]) == EXIT_NO_FEASIBLE_DESIGN
    out = capsys.readouterr().out
    m = re.search(r"A_r0 must exceed ([0-9.]+) mm²", out)
    assert m and 0.062 <= float(m.group(1)) <= 0.064, out
    assert "completed with 0 failures" not in out
    report = (tmp_path / "run" / "report.html").read_text(encoding="utf-8")
    assert "No feasible design" in report and "A_r0 must exceed" in report
    assert "Ranked designs (top" not in report  # no ranking claimed
    assert main(["optimise", str(impossible), "--out", str(tmp_path / "opt")]) == EXIT_NO_FEASIBLE_DESIGN


# ---- item 10: evaluate many designs, compare named ones -----------------------------------------


def test_evaluate_takes_arrays_and_a_ranked_table_and_returns_a_dataframe():
    import pandas as pd

    import explorer

    study = explorer.load_study(ROOT / "studies" / "paper.toml")
    one = explorer.evaluate(study, A_r0="0.1 mm^2", d="1 mm", bender="CMBR08")
    many = explorer.evaluate(study, A_r0=np.array([0.1e-6, 0.12e-6]), d=["1 mm", "0.8 mm"], bender="CMBR08")
    assert isinstance(many, pd.DataFrame) and len(many) == 2
    assert many.loc[0, "stroke_margin_um"] == pytest.approx(one["stroke_margin_um"], rel=1e-12)
    # Table 3 of the paper: x_max = 0.05406 mm at A_r0 = 0.1 mm², d = 1 mm
    assert many.loc[0, "x_max_mm"] == pytest.approx(0.05406, abs=5e-6)
    ranked = explorer.run_study(study).ranked.head(7)
    back = explorer.evaluate(study, ranked)
    for col in ("x_max_mm", "qvr_max_lpm", "stroke_margin_um", "force_margin_N"):
        np.testing.assert_allclose(back[col], ranked[col], rtol=1e-9)
    strings = explorer.evaluate(study, ["paper: A_r0=0.1 mm^2, d=1 mm, bender=CMBR08"])
    assert strings.loc[0, "name"] == "paper"
    assert strings.loc[0, "stroke_margin_um"] == pytest.approx(one["stroke_margin_um"], rel=1e-12)


def test_compare_named_designs_side_by_side(capsys):
    import explorer

    study = explorer.load_study(ROOT / "studies" / "paper.toml")
    table = explorer.compare(
        study,
        ["paper: A_r0=0.1 mm^2, d=1 mm, bender=CMBR08", "mine: A_r0=0.0875, d=0.8, bender=CMBR08"],
        simulate=True,
    )
    assert list(table["name"]) == ["paper", "mine"]
    assert table.loc[1, "A_r0_mm2"] == pytest.approx(0.0875) and table.loc[1, "d_mm"] == pytest.approx(0.8)
    assert table["success"].all()
    # the paper's full-model 1 mm step: 90 % rise in about 5.6 ms (README, measured)
    assert 4.5 < table.loc[0, "rise_time_ms_at_1mm"] < 7.0
    with pytest.raises(explorer.StudyError, match="unknown key"):
        explorer.compare(study, ["x: A_r0=0.1 mm^2, dd=1 mm, bender=CMBR08"])


# ---- item 4: the API takes strings with units wherever it takes a quantity ----------------------

#: public names of the package that take no quantity (classes of results and errors, loaders)
NO_QUANTITY = {
    "StudyResult",
    "Catalog",
    "load_catalog",
    "CatalogError",
    "ExplorerError",
    "StudyError",
    "UnitError",
    "OptimiseResult",
    "OptimiseSpec",
    "Study",
    "default_study",
    "load_study",
    "study_schema",
    "run_study",
    "run_pipeline",
    "optimise",
    "load_calibration",
    "calibrate",
    "Bender",
    "MainStage",
    "Oil",
    "OperatingPoint",
    "datasheet",
    "tune",
    "sensitivity",
    "optimise_robust",
}


def test_every_public_api_function_takes_unit_strings():
    """Item 4: every public name that takes a quantity is called here with strings with units and
    gives what the SI call gives; the others are listed in NO_QUANTITY (a new public name must be
    put in one of the two). datasheet, tune, sensitivity take a design like simulate (checked
    through simulate's design dict; they are minutes of simulation)."""
    import explorer
    from explorer.physics.params import Bender

    study = explorer.load_study(ROOT / "studies" / "paper.toml")
    des = {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08", "x0": "58 um"}
    si = {"A_r0": 1e-7, "d": 1e-3, "bender": "CMBR08", "x0": 58e-6}
    b08 = study.catalog["CMBR08"]
    called = set()

    assert explorer.evaluate(study, **des) == explorer.evaluate(study, **si)
    assert explorer.evaluate(study, A_r0=["0.1 mm^2"], d="1 mm", bender="CMBR08").loc[
        0, "x_max_mm"
    ] == pytest.approx(0.05406, abs=5e-6)  # Table 3
    called.add("evaluate")
    assert explorer.make_design(study, **des) == explorer.make_design(study, **si)
    called.add("make_design")
    assert explorer.Design("0.1 mm^2", "1 mm", b08, "58 um") == explorer.Design(1e-7, 1e-3, b08, 58e-6)
    called.add("Design")
    step = explorer.StepTest(step="0.5 mm", hold_time="15 ms", zero_time="10 ms", repeats=1)
    assert step == explorer.StepTest(step=0.5e-3, hold_time=15e-3, zero_time=10e-3, repeats=1)
    sine = explorer.SineTest(frequency="0.05 kHz", amplitude="500 um", cycles=1, settling_cycles=1)
    assert sine.frequency == pytest.approx(50.0) and sine.amplitude == pytest.approx(0.5e-3)
    called |= {"StepTest", "SineTest"}
    with pytest.raises(explorer.StudyError, match="StepTest.step"):
        explorer.StepTest(step="0.5 kg")  # refused at construction
    res = explorer.simulate(study, des, step)
    ref = explorer.simulate(
        study, si, explorer.StepTest(step=0.5e-3, hold_time=15e-3, zero_time=10e-3, repeats=1)
    )
    assert res.success and res.metrics["rise_time_ms"] == pytest.approx(
        ref.metrics["rise_time_ms"], rel=1e-12
    )
    called.add("simulate")
    s1 = explorer.system_from_study(
        study, A_r0="0.1 mm^2", d="1 mm", bender="CMBR08", x0="58 um", x_max="54 um"
    )
    s2 = explorer.system_from_study(study, A_r0=1e-7, d=1e-3, bender=b08, x0=58e-6, x_max=54e-6)
    assert s1 == s2
    called.add("system_from_study")
    table = explorer.compare(study, [{"name": "paper", **des}])
    assert table.loc[0, "x0_mm"] == pytest.approx(0.058)
    called.add("compare")
    fr = explorer.frequency_response(
        study, des, amplitudes=["0.05 mm"], frequencies=["20 Hz", "0.05 kHz"], refine=0
    )
    fr_si = explorer.frequency_response(study, si, amplitudes=[5.0], frequencies=[20.0, 50.0], refine=0)
    assert fr.attrs["amplitudes"]["amplitude_mm"].iloc[0] == pytest.approx(0.05, rel=1e-9)  # 5 % of 1 mm
    assert fr.equals(fr_si)
    called.add("frequency_response")
    y = explorer.yield_(study, [des], samples=64)
    assert len(y) == 1
    called.add("yield_")
    # Study.replace: a section as a dict of the file's keys, quantities with units
    big = study.replace(main_stage={"spool_diameter": "9 mm"})
    assert big.main_stage.spool_diameter == pytest.approx(9e-3)
    assert big.main_stage.slot_width == study.main_stage.slot_width  # the others are kept
    with pytest.raises(explorer.StudyError, match="spool_diameter"):
        study.replace(main_stage={"spool_diameter": "9 kg"})
    with pytest.raises(explorer.StudyError, match="did you mean 'spool_diameter'"):
        study.replace(main_stage={"spool_diam": "9 mm"})
    with pytest.raises(explorer.StudyError, match="MainStage"):
        study.replace(main_stage="9 mm")
    assert "parsed" in (explorer.Study.replace.__doc__ or "")
    public = {n for n in explorer.__all__ if n != "__version__"}
    assert public - called - NO_QUANTITY == set(), "classify the new public names in this test"
    assert isinstance(b08, Bender)


# ---- item 6: the optimiser's result and the report cached by content hash ------------------------


def _small_paper(study):
    """The paper's study on a coarse grid and a short optimiser front (the same code paths, fast)."""
    return study.replace(
        design_space={
            "A_r0": {"min": "0.05 mm^2", "max": "0.4 mm^2", "n": 15},
            "d": {"min": "0.4 mm", "max": "1.6 mm", "n": 13},
        },
        optimise={"points": 12},
    )


def test_rerun_with_nothing_changed_reads_the_optimiser_and_the_report_back(tmp_path, monkeypatch):
    """A rerun computes neither the optimiser's result nor the report again (the report on disk is
    kept, byte for byte); a changed study recomputes both. (The time a rerun takes is measured in
    benchmarks/bench_pipeline.py.)"""
    import explorer.pipeline.run as run_mod
    from explorer.inputs.study import load_study
    from explorer.pipeline import run_pipeline

    calls = {"optimise": 0, "report": 0}
    real_opt, real_rep = run_mod.optimise, run_mod.write_run_report

    def opt(*a, **k):
        calls["optimise"] += 1
        return real_opt(*a, **k)

    def rep(*a, **k):
        calls["report"] += 1
        return real_rep(*a, **k)

    monkeypatch.setattr(run_mod, "optimise", opt)
    monkeypatch.setattr(run_mod, "write_run_report", rep)
    study = _small_paper(load_study(ROOT / "studies" / "paper.toml"))
    first = run_pipeline(study, tmp_path, confirm_top=0)
    page = (tmp_path / "report.html").read_bytes()
    assert calls == {"optimise": 1, "report": 1}
    second = run_pipeline(study, tmp_path, confirm_top=0)
    assert calls == {"optimise": 1, "report": 1}  # nothing recomputed
    assert (tmp_path / "report.html").read_bytes() == page
    assert second.optimum.optimum == first.optimum.optimum
    assert second.optimum.pareto.equals(first.optimum.pareto)
    # a change the optimiser depends on (the main stage's spool diameter: its flow forces and
    # end areas) invalidates its memo: both again, and another optimum
    bigger = study.replace(main_stage={"spool_diameter": "9 mm"})
    third = run_pipeline(bigger, tmp_path, confirm_top=0)
    assert calls == {"optimise": 2, "report": 2}
    assert third.optimum.optimum != first.optimum.optimum
    # a change of what the run shows only (top_k: rows of the tables) rewrites the report; the
    # optimiser need not run again (test_optimiser_memo_ignores_top_k)
    run_pipeline(bigger.replace(ranking={"top_k": 3}), tmp_path, confirm_top=0)
    assert calls["report"] == 3


def test_optimiser_memo_ignores_top_k(tmp_path, monkeypatch):
    """The optimiser does not read [ranking] top_k: a change of top_k alone reads its result back."""
    import explorer.pipeline.run as run_mod
    from explorer.inputs.study import load_study
    from explorer.pipeline import run_pipeline

    calls = {"optimise": 0}
    real_opt = run_mod.optimise

    def opt(*a, **k):
        calls["optimise"] += 1
        return real_opt(*a, **k)

    monkeypatch.setattr(run_mod, "optimise", opt)
    study = _small_paper(load_study(ROOT / "studies" / "paper.toml"))
    run_pipeline(study, tmp_path, confirm_top=0)
    run_pipeline(study.replace(ranking={"top_k": 3}), tmp_path, confirm_top=0)
    assert calls["optimise"] == 1


# ---- item 11: a console summary at most 120 characters wide --------------------------------------


def test_console_table_fits_120_columns_with_long_failure_text():
    import io

    import pandas as pd

    from explorer.cli.common import CONFIRMED_COLUMNS, print_table

    frame = pd.DataFrame(
        {c: [1.23456789, 2.5] for c in CONFIRMED_COLUMNS if c not in ("bender", "source", "confirmed_status")}
    )
    frame["bender"], frame["source"], frame["confirmed_status"] = "CMBR08", "sweep", ["pass", "fail"]
    frame["failed_requirements"] = [
        "",
        "; ".join(f"settling_time_ms_at_0.{i}mm: never settled" for i in range(9)),
    ]
    buf = io.StringIO()
    print_table(frame, CONFIRMED_COLUMNS, file=buf)
    lines = buf.getvalue().splitlines()
    assert max(map(len, lines)) <= 120
    text = buf.getvalue()
    assert all(c in text for c in CONFIRMED_COLUMNS)  # nothing dropped
    assert "settling_time_ms_at_0.8mm: never settled" in text.replace("\n  ", " ")


def test_run_summary_is_at_most_120_characters_wide(tmp_path, capsys):
    import re

    from explorer.cli.commands import main

    text = (ROOT / "studies" / "paper.toml").read_text(encoding="utf-8")
    text, n = re.subn(
        r"(?m)^A_r0 = \{[^}]*\}", 'A_r0 = { min = "0.05 mm^2", max = "0.4 mm^2", n = 15 }', text
    )
    assert n == 1
    study = tmp_path / "small.toml"
    study.write_text(text, encoding="utf-8")
    assert main(["run", str(study), "--out", str(tmp_path / "r"), "--no-confirm"]) == 0
    lines = capsys.readouterr().out.splitlines()
    wide = [
        ln
        for ln in lines
        if len(ln) > 120 and ln.split(":")[0] not in ("ranked", "study", "report", "pareto", "optimum")
    ]
    assert not wide, wide


# ---- item 9: explorer maps --png writes every figure, mode 0644 -----------------------------------


@pytest.mark.slow  # kaleido starts Chromium and exports seven figures (~30 s)
def test_maps_png_writes_every_figure_of_the_report_mode_0644(tmp_path, capsys):
    pytest.importorskip("kaleido", reason="kaleido is optional: pip install kaleido")
    import os
    import stat

    from explorer.cli.commands import main
    from explorer.inputs.study import load_study
    from explorer.plots.report_page import _slug, map_figures

    old = os.umask(0o022)
    try:
        rc = main(["maps", PAPER, "--out", str(tmp_path), "--png"])
    finally:
        os.umask(old)
    if rc == 2 and "kaleido" in capsys.readouterr().err:
        pytest.skip("kaleido present but cannot export here")
    assert rc == 0
    study = load_study(PAPER)
    names = list(map_figures(study, explorer_result(study)))
    assert "Feasibility map" in names and "Pareto plot" in names and len(names) == 7
    for name in names:
        png = tmp_path / "png" / f"{_slug(name)}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert stat.S_IMODE(png.stat().st_mode) == 0o644, (name, oct(png.stat().st_mode))


def explorer_result(study):
    from explorer.api import run_study

    return run_study(study)


# ---- item 10: explorer compare on the command line --------------------------------------------------


def test_compare_command_side_by_side_and_reference_designs(tmp_path, capsys):

    from explorer.cli.commands import main

    assert (
        main(
            [
                "compare",
                PAPER,
                "--design",
                "paper: A_r0=0.1 mm^2, d=1 mm, bender=CMBR08",
                "--design",
                "mine: A_r0=0.0875, d=0.8, bender=CMBR08",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out.splitlines()
    header = next(ln for ln in out if "paper" in ln and "mine" in ln)
    assert header.split() == ["paper", "mine"]
    x_max = next(ln for ln in out if ln.startswith("x_max_mm")).split()
    assert float(x_max[1]) == pytest.approx(0.05406, abs=5e-5)  # Table 3
    # the study's [[reference_designs]] when no --design is given
    text = (ROOT / "studies" / "paper.toml").read_text(encoding="utf-8")
    if "[[reference_designs]]" not in text:
        text += '\n[[reference_designs]]\nname = "paper"\nA_r0 = "0.1 mm^2"\nd = "1 mm"\nbender = "CMBR08"\n'
    study = tmp_path / "s.toml"
    study.write_text(text, encoding="utf-8")
    rows = _cli_json(capsys, ["compare", str(study), "--json"])
    assert "paper" in [r["name"] for r in rows]
    paper = next(r for r in rows if r["name"] == "paper")
    assert paper["x_max_mm"] == pytest.approx(0.05406, abs=5e-6)
    no_refs = tmp_path / "n.toml"
    no_refs.write_text(text.split("[[reference_designs]]")[0], encoding="utf-8")
    assert main(["compare", str(no_refs)]) == 2
    assert "--design" in capsys.readouterr().err


# ---- item 8: time histories decimated for display, extremes kept ----------------------------------


def test_time_history_decimation_keeps_every_extreme():
    from explorer.plots.time_histories import decimate_minmax

    t = np.linspace(0.0, 40.0, 4001)
    y = np.sin(2 * np.pi * t / 3.7) + 0.01 * np.cos(50 * t)
    y[1234] = 5.0  # a one-sample spike
    tx, ty = decimate_minmax(t, y, 1500)
    assert len(tx) <= 1500 and ty.dtype == np.float32
    assert ty.max() == pytest.approx(5.0) and ty.min() == pytest.approx(y.min(), rel=1e-6)
    assert np.all(np.diff(tx) > 0) and tx[0] == 0.0 and tx[-1] == pytest.approx(40.0)


def test_console_says_what_the_confirmed_designs_are():
    """ "confirmed the top 6 designs" when top_k was 5 and the 6th the study's reference design:
    the console names each kind."""
    from explorer.cli.cmd_run import confirmed_what

    assert (
        confirmed_what(["sweep"] * 5 + ["reference"])
        == "the top 5 designs and 1 reference design of the study"
    )
    assert confirmed_what(["sweep"] * 5 + ["optimiser", "reference", "reference"]) == (
        "the top 5 designs, the optimiser's optimum and 2 reference designs of the study"
    )
    assert confirmed_what(["sweep"]) == "the top 1 design"
    assert confirmed_what(["sweep", "sweep", "optimiser"]) == "the top 2 designs and the optimiser's optimum"


# ---- which controller simulate, compare --simulate and datasheet used --------------------------------


def _auto_tuning_study(tmp_path, tuning: str = "") -> Path:
    """The paper's study with [tuning] mode = "auto" (the default of a study without [tuning]): explorer
    run tunes each design, and one 1 mm step as its only step test."""
    text = (ROOT / "studies" / "paper.toml").read_text(encoding="utf-8")
    text = text.replace('[tuning]\nmode = "fixed"', '[tuning]\nmode = "auto"\n' + tuning)
    text = text.replace('steps = ["0.3 mm", "0.5 mm", "0.7 mm", "1 mm"]', 'steps = ["1 mm"]')
    assert 'mode = "auto"' in text and 'steps = ["1 mm"]' in text
    p = tmp_path / "auto.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_simulate_and_compare_say_which_gains_they_used(tmp_path, capsys):
    """With [tuning] mode = "auto" explorer run tunes each design, but simulate and compare
    --simulate ran the study's fixed [controller] gains without a word (a design "never reached"
    in simulate and passed in run). Now they print the gains and a note, also in --json."""
    from explorer.cli.commands import main

    study = _auto_tuning_study(tmp_path)
    sim = ["simulate", str(study), "--Ar0", "0.1", "--d", "1", "--bender", "CMBR08", "--step", "1"]
    out = _cli_json(capsys, [*sim, "--json"])
    assert out["controller"]["source"] == "fixed" and out["controller"]["K_p_V_per_mm"] == pytest.approx(9.0)
    assert "--tune" in out["controller_note"] and "[controller]" in out["controller_note"]
    assert main(sim) == 0
    text = capsys.readouterr().out
    assert (
        "controller (fixed: the study's [controller]): K_p 9 V/mm" in text and "note: [tuning] mode" in text
    )
    rows = _cli_json(
        capsys,
        [
            "compare",
            str(study),
            "--design",
            "p: A_r0=0.1 mm^2, d=1 mm, bender=CMBR08",
            "--simulate",
            "--json",
        ],
    )
    assert rows[0]["controller"]["source"] == "fixed" and "explorer.tune" in rows[0]["controller_note"]
    # the paper's own study fixes its gains: no note
    out = _cli_json(
        capsys, ["simulate", PAPER, "--Ar0", "0.1", "--d", "1", "--bender", "CMBR08", "--step", "1", "--json"]
    )
    assert out["controller"]["source"] == "fixed" and out["controller_note"] is None


def test_simulate_tune_uses_the_gains_explorer_tune_finds(tmp_path, capsys):
    """--tune: the design's PID tuned as explorer run tunes it (explorer.tune, the study's
    [tuning]; a small budget here)."""
    import explorer

    study = _auto_tuning_study(tmp_path, "max_simulations = 16\nscan = 4\n")
    out = _cli_json(
        capsys,
        [
            "simulate",
            str(study),
            "--Ar0",
            "0.1",
            "--d",
            "1",
            "--bender",
            "CMBR08",
            "--step",
            "1",
            "--tune",
            "--json",
        ],
    )
    assert out["controller"]["source"] == "tuned" and out["controller_note"] is None
    tuned = explorer.tune(explorer.load_study(study), {"A_r0": "0.1 mm^2", "d": "1 mm", "bender": "CMBR08"})
    auto = tuned[tuned["controller"] == "auto"].iloc[0]
    for key in ("K_p_V_per_mm", "K_I_V_per_mm_s", "K_D_V_s_per_mm", "filter_coefficient_per_s"):
        assert out["controller"][key] == pytest.approx(auto[key], rel=1e-9)
    assert out["controller"]["anti_windup"] == auto["anti_windup"]
