"""Dec backlash as a play between the motor and the axis.

A pulse turns the motor; the axis follows only once the motor has taken up the play
on the side it now pushes. After a reversal the first ``play_ms`` of pulse move
nothing (a play operator, in ms of guide pulse).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Backlash"]


@dataclass
class Backlash:
    """The play of one axis, ``play_ms`` of guide pulse (0: none).

    ``motor`` and ``axis`` are the positions (ms) of the motor and of the axis; the
    axis starts engaged on the positive side.
    """

    play_ms: float = 0.0
    motor: float = 0.0
    axis: float = 0.0

    def move(self, pulse_ms: float) -> float:
        """Turn the motor by ``pulse_ms`` (signed); return how far the axis moved (ms)."""
        self.motor += pulse_ms
        if self.motor > self.axis:
            follow = self.motor
        elif self.motor < self.axis - self.play_ms:
            follow = self.motor + self.play_ms
        else:
            return 0.0
        moved, self.axis = follow - self.axis, follow
        return moved
