"""Dec gear play (backlash) and stiction, as a pulse meets them.

The Dec motor turns the worm at once, but the gear it drives is only pushed once
the play between them is taken up: after a reversal the first ``play_ms`` of pulse
(at the guide rate) turn the worm through the gap and move nothing. The slack is
remembered, so a half-crossed gap stays half crossed. Stiction: every pulse loses its
first ``stiction_ms`` breaking the axis free (a shorter pulse moves nothing).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Gear", "GearPlay"]


@dataclass(frozen=True)
class Gear:
    """How the Dec gear misbehaves.

    Parameters
    ----------
    play_ms : float
        The play, in ms of pulse at the guide rate (PHD2's "backlash" figure).
    stiction_ms : float
        Milliseconds of every pulse lost breaking the axis free.
    """

    play_ms: float = 0.0
    stiction_ms: float = 0.0


class GearPlay:
    """The state of the gap: where the worm sits in it, from -play/2 (south) to +play/2."""

    def __init__(self, gear: Gear, engaged: int = 1) -> None:
        self.gear = gear
        self.slack = engaged * gear.play_ms / 2.0
        self._issued: tuple[float, float, int, float] | None = None

    def take(self, sign: int, duration_ms: float, now: float) -> tuple[float, float]:
        """A pulse of ``duration_ms`` towards ``sign`` from ``now``.

        Returns
        -------
        delay_s, moving_ms : float
            When the gear starts moving after ``now`` (s), and for how long it moves (ms).
        """
        lost = min(duration_ms, self.gear.stiction_ms)
        turning = duration_ms - lost
        gap = self.gear.play_ms / 2.0 - sign * self.slack  # ms of turning before the gear moves
        self._issued = (now + lost / 1000.0, self.slack, sign, turning)
        crossed = min(turning, gap)
        self.slack += sign * crossed
        return (lost + crossed) / 1000.0, max(0.0, turning - gap)

    def cut(self, now: float) -> None:
        """The last pulse was stopped at ``now``: the worm stops where it had got to."""
        if self._issued is None:
            return
        turning_from, slack, sign, turning = self._issued
        turned = min(turning, max(0.0, 1000.0 * (now - turning_from)))
        gap = self.gear.play_ms / 2.0 - sign * slack
        self.slack = slack + sign * min(turned, gap)
        self._issued = None
