"""Settling: when the stars are back at the lock position after a dither or a start.

PHD2's rule, which imaging programs expect: a frame is *in range* when it is
trusted and its stars are within ``pixels`` of the lock position; settling
succeeds once the frames have stayed in range for ``time`` seconds, and fails
when ``timeout`` seconds pass first. A science-frame guider sees one frame per
exposure, so ``time`` is reached on the first in-range frame at least ``time``
after the first of its run of in-range frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from donutguide.errors import InputError

__all__ = ["Settle", "SettleProgress", "SettleTracker"]


@dataclass(frozen=True)
class Settle:
    """What settled means: within ``pixels`` for ``time`` s, giving up after ``timeout`` s."""

    pixels: float = 1.5
    time: float = 10.0
    timeout: float = 60.0

    def __post_init__(self) -> None:
        for name in ("pixels", "time", "timeout"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                msg = f"settle {name} must be a number, got {value!r}"
                raise InputError(msg)
            if not math.isfinite(value) or value < 0 or (name == "pixels" and value == 0):
                least = "positive" if name == "pixels" else "zero or more"
                msg = f"settle {name} must be finite and {least}, got {value!r}"
                raise InputError(msg)


@dataclass(frozen=True)
class SettleProgress:
    """Settling after one frame.

    As PHD2's ``Settling`` event (``phdcontrol.cpp``) has them: ``distance`` is the
    frame's distance from the lock (px; NaN for a frame not trusted), ``time`` the
    seconds the frames have been in range so far (0 on the first in range),
    ``settle_time`` the settle time asked for; ``elapsed`` the seconds since settling
    began; ``done`` with ``status`` 0 (settled) or 1 (failed, ``error`` says why).
    """

    distance: float
    time: float
    settle_time: float
    star_locked: bool
    done: bool = False
    status: int = 0
    error: str = ""
    total_frames: int = 0
    dropped_frames: int = 0
    elapsed: float = 0.0


class SettleTracker:
    """Follows the frames after ``start`` (s) until they settle or time runs out."""

    def __init__(self, settle: Settle, start: float):
        self.settle = settle
        self.start = start
        self.in_range_since: float | None = None
        self.frames = 0
        self.dropped = 0

    def expired(self, t: float) -> SettleProgress | None:
        """The failure when ``timeout`` has passed at ``t`` with no frame to settle on,
        else None (asked while no frame comes)."""
        elapsed = t - self.start
        if elapsed < self.settle.timeout:
            return None
        return SettleProgress(
            math.nan,
            0.0,
            self.settle.time,
            False,
            done=True,
            status=1,
            error=f"timed out after {elapsed:.0f} s: no frame settled within "
            f"{self.settle.pixels:g} px for {self.settle.time:g} s",
            total_frames=self.frames,
            dropped_frames=self.dropped,
            elapsed=elapsed,
        )

    def frame(self, t: float, distance: float | None, moving: bool = False) -> SettleProgress:
        """The progress after a frame taken at ``t``; ``distance`` None: not trusted.

        ``moving``: the frame was exposed while the mount moved (a pulse or the dither
        ran): its distance is told, but it neither starts, breaks nor ends the time in
        range.
        """
        self.frames += 1
        trusted = distance is not None and math.isfinite(distance)
        if not trusted:
            self.dropped += 1
        if moving and trusted:
            pass
        elif trusted and distance <= self.settle.pixels:
            self.in_range_since = t if self.in_range_since is None else self.in_range_since
        else:
            self.in_range_since = None
        elapsed = t - self.start
        in_range = 0.0 if self.in_range_since is None else t - self.in_range_since
        progress = {
            "distance": float(distance) if trusted else math.nan,
            "time": in_range,
            "settle_time": self.settle.time,
            "star_locked": trusted,
            "total_frames": self.frames,
            "dropped_frames": self.dropped,
            "elapsed": elapsed,
        }
        judged = trusted and not moving
        if judged and self.in_range_since is not None and in_range >= self.settle.time:
            return SettleProgress(**progress, done=True)
        if elapsed >= self.settle.timeout:
            error = (
                f"timed out after {elapsed:.0f} s waiting for the stars to stay within "
                f"{self.settle.pixels:g} px for {self.settle.time:g} s"
            )
            return SettleProgress(**progress, done=True, status=1, error=error)
        return SettleProgress(**progress)
