"""The continuous trigger (docs/model.md §4.3): ``v ← w`` at every step ``s >= 1``, the limit
of the periodic and event mechanisms (step 0's update is the initial transmission)."""

from __future__ import annotations

from masctl.mechanisms.base import Mechanism


class Continuous(Mechanism):
    name = "continuous"
    label = "every step"
    color = "C5"

    def fires(self, p, state, step):
        return step.s > 0, state


CONTINUOUS = Continuous()
