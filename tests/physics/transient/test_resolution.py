"""The threshold (dead band) of the position loop (explorer.physics.transient.resolution)."""

from explorer.physics.transient import StepTest, simulate, threshold


def test_threshold_bracket_and_preload(system):
    """threshold(): the step it reports reaches half of itself within 20 ms, the one below it
    does not; a smaller pre-compression (less force to overcome at null, eqs 17, 23) lowers it."""
    r = threshold(system)
    assert r["threshold_runs"] == 9
    lo, hi = r["threshold_lower_um"] * 1e-6, r["threshold_um"] * 1e-6
    assert hi / lo < 1.06

    def reaches(s):
        h = simulate(system, StepTest(s, hold_time=20e-3, zero_time=1e-4, repeats=1)).history()
        return (h["X"][h["t"] <= 20e-3] >= 0.5 * s).any()

    assert reaches(hi) and not reaches(lo)
    softer = threshold(system.with_(x0=0.9 * system.x0))
    assert softer["threshold_um"] < r["threshold_um"]
