"""A real night at a slower cadence: its open-loop error as longer exposures would see it.

``factor`` consecutive frames become one: its exposure ``factor`` times as long, its
error their mean (seeing averages down as it does in a longer exposure; the mount's
slower errors stay), measured when the last of them was. A replay of the result guides
the same mount and sky at ``factor`` times the cadence.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from donutguide.guide.replay.rebuild import OpenLoop

__all__ = ["at_cadence"]


def _blocks(values: np.ndarray, factor: int) -> np.ndarray:
    n = values.size // factor * factor
    return values[:n].reshape(-1, factor)


def at_cadence(open_loop: OpenLoop, factor: int) -> OpenLoop:
    """``open_loop`` with every ``factor`` frames averaged into one (see the module)."""
    if factor <= 1:
        return open_loop
    s = open_loop.section
    last = _blocks(np.arange(s.frames), factor)[:, -1]
    zero = np.zeros(last.size)
    section = replace(
        s,
        exposure=s.exposure * factor,
        time=s.time[last],
        ra_raw=zero,
        dec_raw=zero,
        ra_guide=zero,
        dec_guide=zero,
        ra_pulse_ms=zero,
        dec_pulse_ms=zero,
        lock_ra=zero,
        lock_dec=zero,
        settling=_blocks(s.settling, factor).any(axis=1),
        restarted=np.zeros(last.size, bool),
        dithered=np.zeros(last.size, bool),
    )
    ra = _blocks(open_loop.ra, factor).mean(axis=1)
    dec = _blocks(open_loop.dec, factor).mean(axis=1)
    return OpenLoop(section, ra, dec, open_loop.backlash_dec_ms)
