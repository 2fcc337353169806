"""The optimiser's closed-form helpers along A_r0 (explorer.analysis.optimise.context): the
search for the first operating A_r0 is bounded."""

from __future__ import annotations

import math


def test_first_operating_is_bounded():
    """Defect 4, the search itself: an operating flag that is never true gives +inf after a
    bounded number of evaluations; one that turns true inside the range gives its edge."""
    from explorer.analysis.optimise.context import MAX_BISECT, MAX_ULP_STEPS, first_operating

    class Stage:
        def __init__(self, edge):
            self.edge, self.calls = edge, 0

        def ar0_quantities(self, A):
            self.calls += 1
            return (None, None, None, None, A > self.edge)

    never = Stage(math.inf)
    assert first_operating(never, 1e-8, 1e-6) == math.inf
    assert never.calls <= MAX_ULP_STEPS + 1
    edge = Stage(3e-7)
    got = first_operating(edge, 1e-8, 1e-6)
    assert 3e-7 < got <= 3e-7 * (1 + 1e-12) and edge.calls <= MAX_ULP_STEPS + MAX_BISECT + 2
