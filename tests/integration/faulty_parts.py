"""Run parts that go wrong at a given time, for the tests of how a run ends."""

from __future__ import annotations

import math


class NaNCurrentAfter:
    """A current whose speed becomes NaN at ``t_bad``: the FMU refuses the step's input."""

    def __init__(self, inner, t_bad):
        self.inner, self.t_bad = inner, t_bad

    def evaluate(self, t):
        v, d = self.inner.evaluate(t)
        return (math.nan if t >= self.t_bad else v), d

    def evaluate_block(self, times, out):
        self.inner.evaluate_block(times, out)
        out[times >= self.t_bad, 0] = math.nan
        return out
