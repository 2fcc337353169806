"""One design's full-model test as ``explorer simulate --json`` reports it: the test of the
given step or sine, the controller (the study's fixed gains or the design's tuned ones) and the
record (the full model, which imports numba, loads on the first test: the command line's fast
commands import the controller record from here). The command line (:mod:`explorer.cli.cmd_simulate`) and the serve endpoints
(:mod:`explorer.serve`) both print this record, so that they agree value for value.
"""

from __future__ import annotations

from explorer.core.errors import StudyError
from explorer.inputs.study.tests import resolve_tests

__all__ = ["controller_used", "fixed_gains_note", "GAINS_SHOWN", "make_test", "simulate_record"]

#: the gains shown, in the units of the study file: (key, Controller field, factor from SI, unit)
GAINS_SHOWN = (
    ("K_p_V_per_mm", "K_p", 1e-3, "V/mm"),
    ("K_I_V_per_mm_s", "K_I", 1e-3, "V/(mm*s)"),
    ("K_D_V_s_per_mm", "K_D", 1e-3, "V*s/mm"),
    ("filter_coefficient_per_s", "filter_coefficient", 1.0, "1/s"),
)


def controller_used(controller, source: str) -> dict:
    """What a command reports of the controller it simulated with (``--json``: ``controller``):
    ``source`` (``"fixed"``: the study's [controller]; ``"tuned"``), the gains in the study
    file's units and ``anti_windup``."""
    out = {"source": source}
    for key, field, factor, _unit in GAINS_SHOWN:
        out[key] = float(getattr(controller, field)) * factor
    out["anti_windup"] = str(getattr(controller, "anti_windup", ""))
    return out


def fixed_gains_note(study, tune_option: bool = True) -> str | None:
    """The one-line note when the study's ``[tuning] mode`` is "auto" (explorer run tunes each
    design) but the command used the study's fixed [controller] gains; None otherwise."""
    if not getattr(getattr(study, "tuning", None), "auto", False):
        return None
    how = "--tune (or explorer.tune) gives" if tune_option else "explorer.tune(study, design) or run give"
    return (
        f'note: [tuning] mode is "auto" (explorer run tunes each design); these are the study\'s fixed '
        f"[controller] gains: {how} the tuned ones"
    )


def _grid_advice(message: str, test, source) -> str:
    """The grid check's message with its advice said for this command: the output step is the
    study's ``[solver] output_step`` (the command line has no option for it); a sine too long
    for the grid can also be a higher ``--sine``."""
    if "; set output_step" not in message:
        return message
    message = message.replace("; set output_step", "; set the study's [solver] output_step", 1)
    message += f" (in {source}; the command line has no option for it)"
    if test.kind == "sine" and "lasts" in message:
        message += ", or give a higher --sine"
    return message


def make_test(study, *, step=None, sine=None, amplitude=None):
    """The StepTest (``step`` [m]) or SineTest (``sine`` [Hz], ``amplitude`` [m], default the
    study's ``[tests] sine_amplitude``) of ``explorer simulate``; StudyError (one line) for a
    step or amplitude beyond the stroke or a test the study's output grid cannot hold."""
    from explorer.physics.transient import SineTest, StepTest
    from explorer.physics.transient.grid import check_output_grid

    X_max = study.main_stage.max_stroke
    if (step is None) == (sine is None):
        raise StudyError("give one test: --step MM or --sine HZ")
    if step is not None:
        if not 0 < step <= X_max * (1 + 1e-12):
            raise StudyError(
                f"--step {step * 1e3:g} mm: the step must be > 0 and at most the stroke, {X_max * 1e3:g} mm"
            )
        test = StepTest(step=step)
    else:
        # the study's sine amplitude unless --amplitude is given (no hidden 1 mm)
        amp = amplitude if amplitude is not None else resolve_tests(study).sine_amplitude
        where = "--amplitude" if amplitude is not None else f"{study.source}: [tests] sine_amplitude"
        if not 0 < amp <= X_max * (1 + 1e-12):
            raise StudyError(
                f"{where} {amp * 1e3:g} mm: the sine amplitude must be > 0 and at most "
                f"the stroke, {X_max * 1e3:g} mm"
            )
        test = SineTest(frequency=sine, amplitude=amp)
    sol = study.solver  # a grid too coarse or too long for the test: refused, with what works
    try:
        check_output_grid(
            test, sol.output_step, study.main_stage.max_velocity, f"{study.source} {test.kind} test"
        )
    except StudyError as exc:
        raise StudyError(_grid_advice(str(exc), test, study.source)) from None
    return test


def simulate_record(
    study,
    design: dict,
    *,
    step=None,
    sine=None,
    amplitude=None,
    tune: bool = False,
    tune_option: bool = True,
    before_run=None,
):
    """(record, result, Design) of one design (``design``: ``A_r0``, ``d``, ``bender``, ``x0``,
    SI or unit strings) under the test of :func:`make_test` in the full model: the record is the
    ``simulate --json`` object. ``tune``: the design's PID tuned as explorer run does
    (:func:`explorer.tune`), otherwise the study's [controller] gains (with the note when
    ``[tuning] mode`` is "auto"). ``before_run()`` is called once every input is checked,
    before the tuning and the simulation (the command line checks its --plot file there)."""
    from explorer.analysis.designs.full_model import design_system
    from explorer.physics.transient import simulate

    des, rec, system = design_system(study, design)
    test = make_test(study, step=step, sine=sine, amplitude=amplitude)
    if before_run is not None:
        before_run()
    if tune:
        from explorer.pipeline.design_dynamics import tune as tune_design  # the tuner only when asked for

        system = tune_design(study, design).attrs["system"]
        controller, note = controller_used(system.controller, "tuned"), None
    else:
        controller, note = controller_used(system.controller, "fixed"), fixed_gains_note(study, tune_option)
    res = simulate(system, test)
    out = {
        "success": bool(res.success),
        "message": res.message,
        **res.metrics,
        "design": {k: rec[k] for k in ("bender", "A_r0_mm2", "d_mm", "x0_mm", "x_max_mm")},
        "controller": controller,
        "controller_structure": system.controller.structure,
        "controller_note": note,
        "wall_s": res.stats.get("wall_s"),
    }
    return out, res, des
