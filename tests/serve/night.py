"""A short night of the guider's events from frames rendered at known shifts and measured."""

from __future__ import annotations

import math

import numpy as np

from donutguide import Reference
from donutguide.guide.events import Correction, FrameMeasured, FrameRefused, ReferenceChanged
from donutguide.serve.monitor.png import stretch
from tests.helpers import rendered_pair

__all__ = ["ANGLE", "SHAPE", "frame_events", "reference_event", "refused_event", "shifts"]

SHAPE = (128, 128)
ANGLE = 30.0  # degrees from +x to the RA axis on the detector, for ra_px / dec_px


def shifts(count: int, seed: int = 1) -> np.ndarray:
    """``count`` star motions (x, y) px, a guided night's few tenths of a pixel."""
    return np.random.default_rng(seed).normal(0.0, 0.3, size=(count, 2))


def _along_axes(x: float, y: float) -> tuple[float, float]:
    a = math.radians(ANGLE)
    return x * math.cos(a) + y * math.sin(a), -x * math.sin(a) + y * math.cos(a)


def reference_event() -> tuple[Reference, ReferenceChanged]:
    image, _, stars = rendered_pair(shape=SHAPE, n_stars=25, seed=3)
    inside = (stars.x > 0) & (stars.x < SHAPE[1] - 1) & (stars.y > 0) & (stars.y < SHAPE[0] - 1)
    bright = [k for k in np.argsort(stars.flux)[::-1] if inside[k]][:5]
    event = ReferenceChanged(
        file="ref.fits",
        source="this frame",
        field="TARGET",
        shape=SHAPE,
        stars=tuple((float(stars.x[k]), float(stars.y[k])) for k in bright),
        lock=(63.5, 63.5),
    )
    return Reference(image, max_shift=10), event


def frame_events(reference: Reference, motions: np.ndarray, *, start: int = 1, t0: float = 0.0):
    """One `FrameMeasured` per motion, each from a frame rendered there and measured;
    the RA pulse asks back 100 ms per pixel."""
    events = []
    for k, (dx, dy) in enumerate(motions, start=start):
        _, frame, _ = rendered_pair((dx, dy), shape=SHAPE, n_stars=25, seed=3)
        shift = reference.measure(frame)
        ra_px, dec_px = _along_axes(shift.x, shift.y)
        pulse = Correction(
            "ra",
            "pid",
            100.0 * ra_px,
            abs(100.0 * ra_px),
            abs(100.0 * ra_px),
            "W" if ra_px > 0 else "E",
        )
        events.append(
            FrameMeasured(
                number=k,
                row=k + 1,
                file=f"frame-{k:04d}.fits",
                t_start=t0 + 10.0 * k,
                exposure=8.0,
                state="guiding",
                shift=shift,
                ra_px=ra_px,
                dec_px=dec_px,
                corrections=(pulse, Correction("dec", "pid", 0.0)),
                preview=stretch(frame[::2, ::2]),
            )
        )
    return events


def refused_event(number: int, t_start: float) -> FrameRefused:
    return FrameRefused(
        number=number,
        row=number + 1,
        file=f"frame-{number:04d}.fits",
        t_start=t_start,
        state="guiding",
        reason="no clear correlation peak: thick cloud",
    )
