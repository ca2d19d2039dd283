"""The controllers a night is replayed through, behind one small interface.

A guider is told, frame by frame, when the frame was measured and the star's distance
from the lock position (px along RA and Dec, PHD2's signs), and answers the pulses it
sends (ms, signed as the distance they correct). It sees only the frames up to now.

- `DonutguideGuider`: a `Controller` called exactly as ``guide/correct.py`` calls it
  (errors in ms of pulse, the frame's mid-exposure time, the next exposure's start
  and end), with the pulse it asked for recorded as applied.
- `PHD2Guider`: PHD2's Hysteresis (RA) and Resist Switch (Dec) algorithms, their pulse
  the guide distance over the calibration's rate, within the log's longest pulse.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from donutguide.guide.control import Controller
from donutguide.guide.replay.log import LogSection
from donutguide.settings import ControlSettings

__all__ = ["DonutguideGuider", "PHD2Guider"]


@dataclass
class PHD2Guider:
    """PHD2's algorithms (``ra``, ``dec``: objects with ``result(px) -> px``).

    ``as_logged``: also as PHD2 did on the log's own restarts (algorithms reset when
    guiding resumed or the lock moved) and dithers (the whole distance moved at once),
    for a replay that keeps the log's lock moves; and a distance that the log's three
    decimals cannot tell from the minimum move is taken on the side the log's own
    decision shows (a check of the rebuild, not a controller).
    """

    section: LogSection
    ra: object
    dec: object
    as_logged: bool = False
    guide_px: list = field(default_factory=list)  # what the algorithms asked, per frame

    def decide(self, time: float, ra_px: float, dec_px: float) -> tuple[float, float]:
        """The pulses (ms) for a frame measured at ``time`` with the star at (ra, dec) px."""
        del time
        k = len(self.guide_px)
        if self.as_logged and self.section.restarted[k]:
            self.ra.reset()
            self.dec.reset()
        if self.as_logged:
            ra_px = _side(ra_px, self.ra.min_move, self.section.ra_guide[k])
            dec_px = _side(dec_px, self.dec.min_move, self.section.dec_guide[k])
        if self.as_logged and self.section.dithered[k]:
            asked = (ra_px, dec_px)
        else:
            asked = (self.ra.result(ra_px), self.dec.result(dec_px))
        self.guide_px.append(asked)
        rates = (self.section.x_rate, self.section.y_rate)
        return tuple(
            _pulse_ms(px, rate, limit)
            for px, rate, limit in zip(asked, rates, self.section.max_ms, strict=True)
        )


def _side(px: float, min_move: float, logged: float) -> float:
    """``px`` just above or below ``min_move`` as the log's guide distance shows, when
    its 3 decimals leave it undecided; otherwise ``px`` itself."""
    if abs(abs(px) - min_move) > 0.0006:
        return px
    return math.copysign(min_move * (1.001 if logged else 0.999), px)


def _pulse_ms(px: float, rate: float, limit: float) -> float:
    """PHD2's pulse for a guide distance: at ``rate`` px/s, at most ``limit`` ms (left
    unrounded, as the rebuild takes the log's pulses from their guide distances)."""
    ms = min(abs(px) / rate * 1000.0, limit)
    return math.copysign(ms, px) if ms else 0.0


@dataclass
class DonutguideGuider:
    """A donutguide `Controller` with ``settings``, replayed on ``section``."""

    section: LogSection
    settings: ControlSettings = field(default_factory=ControlSettings)
    intervals: list = field(default_factory=list)
    last: float | None = None

    def __post_init__(self) -> None:
        self.controller = Controller(self.settings)

    def decide(self, time: float, ra_px: float, dec_px: float) -> tuple[float, float]:
        """The pulses (ms) for a frame measured at ``time`` with the star at (ra, dec) px."""
        cadence = self._cadence(time)
        exposure = self.section.exposure or cadence
        t_start = time - exposure
        next_start = t_start + cadence
        rates = np.array([self.section.x_rate, self.section.y_rate]) / 1000.0  # px per ms
        errors = np.array([ra_px, dec_px]) / rates
        decisions = self.controller.decide(
            errors, t_start + 0.5 * exposure, next_start, next_start + exposure, (0.0, 0.0)
        )
        pulses = []
        for axis, decision in zip(self.controller.axes, decisions, strict=True):
            axis.applied(decision.requested_ms)
            pulses.append(-decision.requested_ms)
        return pulses[0], pulses[1]

    def _cadence(self, time: float) -> float:
        """The cadence known so far: the median interval between the frames seen."""
        if self.last is not None:
            self.intervals.append(time - self.last)
            del self.intervals[:-50]
        self.last = time
        if not self.intervals:
            return self.section.exposure or 1.0
        return float(np.median(self.intervals))
