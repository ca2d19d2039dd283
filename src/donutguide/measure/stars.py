"""A pixel-level check of a shift: are the reference's brightest stars where it says?

The strip check (`donutguide.measure.verify`) compares coarse strips, 16 px or more
across; two unrelated sparse fields whose few brightest stars happen to line up in
both projections can pass it. This check looks at the pixels themselves: the light
in a small box around each of the reference's brightest peaks must be found, moved
by the shift, in the frame, in proportion to the frame's overall starlight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from donutguide.measure.sky import Sky

__all__ = ["BrightPeaks", "found_fraction"]

_PEAKS = 48  # brightest peaks kept
_SIGMAS = 10.0  # a peak's box must hold this many box-noise sigmas above the sky
_HALF = 2  # the box is (2 * _HALF + 1) pixels square: seeing changes stay inside
_EXPECTED_SIGMAS = 6.0  # a peak is asked for only where the frame should show it clearly
_SHARE = 0.25  # of the light expected in a box, what counts as found
_BRIGHT_SIGMAS = 5.0  # pixels looked at: this far above the sky
_CANDIDATES = 20000  # at most this many of them (the brightest)
_STARLIKE = 1.5  # a star's box holds this much more than its brightest pixel, at least


@dataclass(frozen=True)
class BrightPeaks:
    """The reference's brightest local peaks and the light in the box around each."""

    rows: np.ndarray
    cols: np.ndarray
    light: np.ndarray  # box sums above the sky

    @classmethod
    def of(cls, image: np.ndarray, sky: Sky, defects) -> BrightPeaks:
        """Find them in ``image`` (its fitted ``sky``), skipping the ``defects`` (rows, cols).

        Only pixels well above the sky are looked at (the brightest few thousand), so
        the cost is that of one comparison over the frame. A peak must be star-like:
        its box holds more light than its one brightest pixel (not a hot pixel or a
        cosmic ray), and no two peaks share a box.
        """
        height, width = image.shape
        noise = sky.noise
        flat = np.asarray(image).ravel()
        bright = np.flatnonzero(flat > sky.level + _BRIGHT_SIGMAS * noise)
        if bright.size > _CANDIDATES:
            bright = bright[np.argpartition(flat[bright], -_CANDIDATES)[-_CANDIDATES:]]
        rows, cols = np.divmod(bright, width)
        inside = (rows >= _HALF) & (rows < height - _HALF) & (cols >= _HALF)
        inside &= cols < width - _HALF
        rows, cols = rows[inside], cols[inside]
        light = _boxes(image, rows, cols, sky)
        top = flat[rows * width + cols].astype(np.float64) - sky.at(rows, cols)
        box_noise = noise * (2 * _HALF + 1)
        good = (light > _SIGMAS * box_noise) & (light > _STARLIKE * top)
        if defects is not None and len(defects[0]):
            marked = np.zeros(image.shape, dtype=bool)  # defects and masked pixels
            marked[defects[0], defects[1]] = True
            good &= ~_box_pixels(marked, rows, cols).any(axis=(1, 2))
        rows, cols, light = rows[good], cols[good], light[good]
        picked: list[int] = []
        taken = np.zeros(rows.size, dtype=bool)
        for index in np.argsort(light)[::-1]:
            if taken[index]:
                continue
            picked.append(int(index))
            if len(picked) == _PEAKS:
                break
            taken |= (np.abs(rows - rows[index]) <= 2 * _HALF) & (
                np.abs(cols - cols[index]) <= 2 * _HALF
            )
        keep = np.array(picked, dtype=np.int64)
        return cls(rows[keep], cols[keep], light[keep])


def _box_pixels(image: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """The pixels of the box centred on each (row, col), all inside: (n, size, size)."""
    offsets = np.arange(-_HALF, _HALF + 1)
    return image[
        rows[:, None, None] + offsets[None, :, None], cols[:, None, None] + offsets[None, None, :]
    ]


def _boxes(image: np.ndarray, rows: np.ndarray, cols: np.ndarray, sky: Sky) -> np.ndarray:
    """Light above the sky surface in the box centred on each (row, col) (all inside)."""
    light = _box_pixels(image, rows, cols).sum(axis=(1, 2), dtype=np.float64)
    return light - sky.at(rows, cols) * (2 * _HALF + 1) ** 2


def found_fraction(
    peaks: BrightPeaks,
    frame: np.ndarray,
    sky: Sky,
    shift: tuple[float, float],
    flux_ratio: float,
    matrix: np.ndarray | None = None,
) -> tuple[float, int]:
    """Share of the peaks whose light the frame shows where ``shift`` puts it.

    ``shift`` is the motion at the frame centre and ``matrix`` (2x2, None: the
    identity) the turn and change of scale about it. Only peaks inside the frame
    after the motion, and expected there clearly (their light times
    ``flux_ratio`` well above the box noise), are asked for. Returns (share
    found, peaks asked for); the share is NaN when none are.
    """
    height, width = frame.shape
    x, y = shift
    if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(flux_ratio)) or flux_ratio <= 0:
        return float("nan"), 0
    if matrix is None:
        rows = peaks.rows + int(np.rint(y))
        cols = peaks.cols + int(np.rint(x))
    else:
        cx, cy = 0.5 * (width - 1), 0.5 * (height - 1)
        u, v = peaks.cols - cx, peaks.rows - cy
        cols = np.rint(cx + x + matrix[0, 0] * u + matrix[0, 1] * v).astype(np.int64)
        rows = np.rint(cy + y + matrix[1, 0] * u + matrix[1, 1] * v).astype(np.int64)
    box_noise = sky.noise * (2 * _HALF + 1)
    expected = peaks.light * flux_ratio
    asked = (
        (rows >= _HALF)
        & (rows < height - _HALF)
        & (cols >= _HALF)
        & (cols < width - _HALF)
        & (expected > _EXPECTED_SIGMAS * box_noise)
    )
    if not asked.any():
        return float("nan"), 0
    rows, cols, expected = rows[asked], cols[asked], expected[asked]
    light = _boxes(frame, rows, cols, sky)
    found = light > np.maximum(_SHARE * expected, 3.0 * box_noise)
    return float(found.mean()), int(found.size)
