"""Telling the observer when the field has turned since the reference.

A field that turns under a guider held on one point smears the stars far from it:
polar misalignment turns it slowly all night, a rotator or a meridian flip turns it
at once. `TurnWatch` follows the measured ``Shift.rotation`` and says it once each
time the turn grows past a step: the limit, twice the limit, four times...; and once
when it is back within the limit (by a margin, so that a turn that wavers about a
step is not said at every frame).
"""

from __future__ import annotations

import math

_BACK = 0.8  # of the limit: a turn back below this is said to be back within it

__all__ = ["TurnWatch"]


class TurnWatch:
    """Says when the field's turn since the reference crosses ``limit`` degrees.

    Parameters
    ----------
    limit : float
        Degrees of turn that are said (0: never).
    """

    def __init__(self, limit: float):
        if not (math.isfinite(limit) and limit >= 0):
            msg = f"limit must be a number of degrees >= 0 (0 = off), got {limit!r}"
            raise ValueError(msg)
        self.limit = limit
        self.step = 0  # 0 within the limit; k past limit * 2**(k - 1)

    def reset(self) -> None:
        """A new reference: the turn is counted from it."""
        self.step = 0

    def _step(self, turn: float) -> int:
        if turn <= self.limit:
            return 0
        return 1 + math.floor(math.log2(turn / self.limit))

    def check(self, name: str, rotation: float) -> str:
        """The sentence to say for frame ``name`` turned by ``rotation`` deg ("" for none)."""
        if not self.limit or not math.isfinite(rotation):
            return ""
        turn, previous = abs(rotation), self.step
        step = 0 if turn <= _BACK * self.limit else max(previous, self._step(turn))
        self.step = step
        if step == previous:
            return ""
        turned = f"the field in {name} has turned {rotation:+.2f} deg since the reference"
        if step == 0:
            return f"{turned}: back within the limit of {self.limit:g} deg"
        past = f"{2 ** (step - 1)}x " if step > 1 else ""
        return (
            f"{turned}, past {past}the limit of {self.limit:g} deg (polar misalignment, "
            "a rotator or a flip?): stars away from the guide point drift"
        )
