"""Measuring Dec backlash as PHD2's guiding assistant does: North pulses, then South.

First North pulses clear any play (until three moves in a row go North), then ``steps``
North pulses are measured (the North rate), then as many South pulses. The South
moves start late by the play: the steady South positions lie on a line of the North
rate, offset from the turning point by the backlash. PHD2 reads the backlash off the
first two South moves that reach 90 % of the median North move; here the line is fitted
to every steady South position (and the turning point to every still one), which the
seeing's scatter biases less. Drift measured beforehand is taken out of the positions.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from donutguide.errors import DonutguideError
from donutguide.mounts.base import Direction

__all__ = ["BacklashError", "BacklashResult", "measure_backlash"]

Step = Callable[[Direction, float], tuple[float, float]]
"""Pulses the mount, takes a frame; returns (time s, Dec position) in any one unit."""

_CLEARING = 3  # North moves in a row that show the play is taken up
_MAX_CLEARING = 20


class BacklashError(DonutguideError):
    """The Dec axis did not move as the measurement needs."""


@dataclass(frozen=True)
class BacklashResult:
    """Dec backlash, in ms of pulse at the measured North rate.

    Attributes
    ----------
    backlash_ms : float
        Pulse lost after a reversal from North to South.
    north_rate : float
        Dec motion per ms of North pulse (the unit of ``step``'s positions per ms).
    scatter_ms : float
        The South positions' scatter about their line, as ms of pulse.
    north, south : ndarray
        The drift-corrected positions after each measured pulse.
    """

    backlash_ms: float
    north_rate: float
    scatter_ms: float
    north: np.ndarray
    south: np.ndarray


def _walk(step: Step, direction: Direction, pulse_ms: float, count: int, drift: float):
    """Positions (drift taken out) before and after each of ``count`` pulses."""
    return np.array([_corrected(step(direction, pulse_ms), drift) for _ in range(count)])


def _corrected(sample: tuple[float, float], drift: float) -> float:
    t, position = sample
    return position - drift * t


def _clear(step: Step, pulse_ms: float, drift: float, start: float) -> float:
    """North pulses until ``_CLEARING`` moves in a row go the same way; the last position."""
    last, run, sign = start, 0, 0.0
    for _ in range(_MAX_CLEARING):
        position = _corrected(step(Direction.NORTH, pulse_ms), drift)
        move = position - last
        run = run + 1 if sign == 0.0 or move * sign > 0 else 1
        sign, last = math.copysign(1.0, move), position
        if run >= _CLEARING and abs(move) > 0:
            return position
    msg = f"{_MAX_CLEARING} North pulses of {pulse_ms:g} ms did not move the stars steadily North"
    raise BacklashError(msg)


def measure_backlash(
    step: Step, *, pulse_ms: float, steps: int = 12, drift_per_s: float = 0.0, start: float = 0.0
) -> BacklashResult:
    """Measure Dec backlash by ``steps`` North pulses of ``pulse_ms``, then as many South.

    Parameters
    ----------
    step : callable(direction, ms) -> (t, position)
        Pulses the mount and returns the time (s) and the Dec position after it.
    pulse_ms : float
        Each pulse, ms; ``steps * pulse_ms`` must exceed the backlash (by a few pulses).
    drift_per_s : float
        Dec drift measured before (position units per s), taken out of every position.
    start : float
        The Dec position before the first pulse.

    Raises
    ------
    BacklashError
        When the axis does not move North steadily, or South at all.
    """
    before = _clear(step, pulse_ms, drift_per_s, start)
    walked = _walk(step, Direction.NORTH, pulse_ms, steps, drift_per_s)
    north = np.concatenate([[before], walked])
    walked = _walk(step, Direction.SOUTH, pulse_ms, steps, drift_per_s)
    south = np.concatenate([[north[-1]], walked])
    pulses = pulse_ms * np.arange(steps + 1)
    rate, intercept = np.polyfit(pulses, north, 1)
    if abs(rate * pulse_ms * steps) <= 3 * np.std(np.diff(north)) / math.sqrt(steps):
        msg = f"{steps} North pulses of {pulse_ms:g} ms did not move the stars measurably"
        raise BacklashError(msg)
    lost = pulses - (south[0] - south) / rate  # per South pulse: ms that moved nothing
    backlash = float(np.median(lost))
    for _ in range(3):  # the still positions (inside the play) tell the turning point
        still = pulses < backlash - 0.5 * pulse_ms
        moving = pulses > backlash + 0.5 * pulse_ms
        if moving.sum() < 3:
            msg = (
                f"the South pulses ({steps} x {pulse_ms:g} ms) hardly moved the stars: "
                f"the backlash is more than ~{steps * pulse_ms - 3 * pulse_ms:.0f} ms"
            )
            raise BacklashError(msg)
        turning = np.mean(np.concatenate([[intercept + rate * pulses[-1]], south[still]]))
        lost = pulses - (turning - south) / rate
        backlash = float(np.mean(lost[moving]))
    scatter = float(np.std(lost[moving]))
    return BacklashResult(max(0.0, backlash), float(rate), scatter, north, south)
