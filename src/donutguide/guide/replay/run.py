"""Guiding a rebuilt section again, frame by frame at the log's own times.

Each frame, the guider sees the star where the open-loop error less every correction
it made so far puts it, and answers its pulses; they move the star from the next frame
on (the Dec ones through the play of `Backlash` when the replay is given one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from donutguide.guide.replay.backlash import Backlash
from donutguide.guide.replay.rebuild import OpenLoop

__all__ = ["Run", "logged", "replay", "unguided"]


@dataclass(frozen=True)
class Run:
    """One controller's night on one section: the star's distance from the lock (px)
    and the pulses sent (ms, signed), per frame."""

    name: str
    ra: np.ndarray
    dec: np.ndarray
    ra_ms: np.ndarray
    dec_ms: np.ndarray


def replay(name: str, open_loop: OpenLoop, guider, *, lock_moves: bool = False) -> Run:
    """Guide ``open_loop`` with ``guider`` (``decide(time, ra_px, dec_px) -> (ms, ms)``).

    ``lock_moves``: the lock moves as it did in the log (dithers kept), instead of
    staying where the section began.
    """
    section = open_loop.section
    lock = np.stack([section.lock_ra, section.lock_dec], axis=1) * lock_moves
    play = Backlash(open_loop.backlash_dec_ms)
    rates = (section.x_rate / 1000.0, section.y_rate / 1000.0)
    n = section.frames
    seen = np.zeros((n, 2))
    sent = np.zeros((n, 2))
    moved = np.zeros(2)
    for k in range(n):
        star = (open_loop.ra[k] - moved[0] - lock[k, 0], open_loop.dec[k] - moved[1] - lock[k, 1])
        seen[k] = star
        ra_ms, dec_ms = guider.decide(float(section.time[k]), *star)
        sent[k] = (ra_ms, dec_ms)
        moved += (ra_ms * rates[0], play.move(dec_ms) * rates[1])
    return Run(name, seen[:, 0], seen[:, 1], sent[:, 0], sent[:, 1])


def logged(open_loop: OpenLoop) -> Run:
    """What the log itself shows: its raw distances and its pulses."""
    s = open_loop.section
    return Run("logged", s.ra_raw, s.dec_raw, s.ra_pulse_ms, s.dec_pulse_ms)


def unguided(open_loop: OpenLoop) -> Run:
    """No pulses at all: the open-loop error itself."""
    zero = np.zeros(open_loop.section.frames)
    return Run("unguided", open_loop.ra, open_loop.dec, zero, zero)
