"""A pixel-level check of a shift: are the reference's brightest stars where it says?

The strip check (`donutguide.measure.judge.agreement`) compares coarse strips, 16 px or more
across; two unrelated sparse fields whose few brightest stars happen to line up in
both projections can pass it. This check looks at the pixels themselves: the light
in a small box around each of the reference's brightest peaks must be found, moved
by the shift, in the frame, in proportion to the frame's overall starlight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from donutguide.measure.clean.projections import Projections
from donutguide.measure.clean.starlight import Patches, starlight_patches
from donutguide.measure.shift import frame_centre

__all__ = ["BrightPeaks", "Stars", "found_in", "stars_in_place"]

_PEAKS = 48  # brightest peaks kept
_SIGMAS = 10.0  # a peak's box must hold this many box-noise sigmas above the sky
_HALF = 2  # the box is (2 * _HALF + 1) pixels square: seeing changes stay inside
_EXPECTED_SIGMAS = 6.0  # a peak is asked for only where the frame should show it clearly
_SHARE = 0.25  # of the light expected in a box, what counts as found
_BRIGHTER = 3.0  # and what is too much: another star (better seeing gives up to ~2.5)
_BRIGHT_SIGMAS = 5.0  # pixels looked at: this far above the sky
_CANDIDATES = 20000  # at most this many of them (the brightest)
_STARLIKE = 1.5  # a star's box holds this much more than its brightest pixel, at least
_PLACED = 0.75  # px per axis: a peak's light centred this far from where it should be is found
# a box centroid's noise (both frames), times its light over the noise of a pixel
_CENTROID_SPREAD = np.sqrt(2.0 * (2 * _HALF + 1) * 10.0)
_SETTLED = 8  # this many of the reference's stars asked settle the match without the frame's


@dataclass(frozen=True)
class Stars:
    """Of the brightest stars of one frame, how many the other shows where the motion puts them."""

    found: int = 0
    asked: int = 0
    known: int = 0  # the stars the frame has in all (peaks found in it)
    inside: int = 0  # of them, those the motion puts inside the other frame

    @property
    def share(self) -> float:
        """Found over asked (NaN when none was asked)."""
        return self.found / self.asked if self.asked else float("nan")


@dataclass(frozen=True)
class BrightPeaks:
    """A frame's brightest local peaks, the light in the box around each and its centroid."""

    rows: np.ndarray
    cols: np.ndarray
    light: np.ndarray  # box sums, cleaned (see `_clean_boxes`)
    centre: np.ndarray  # (n, 2): the light's centroid (x, y) in the box, from its middle

    @classmethod
    def of(cls, projections: Projections) -> BrightPeaks:
        """Find them in the frame of ``projections``, skipping its defects and masked pixels.

        Only pixels well above the sky are looked at (the brightest few thousand), so
        the cost is that of one comparison over the frame. A peak must be star-like:
        its box holds more light than its one brightest pixel (not a hot pixel or a
        cosmic ray), and no two peaks share a box.
        """
        image, sky = projections.pixels, projections.sky
        height, width = image.shape
        flat = np.asarray(image).ravel()
        bright = np.flatnonzero(flat > sky.level + _BRIGHT_SIGMAS * sky.noise)
        if bright.size > _CANDIDATES:
            bright = bright[np.argpartition(flat[bright], -_CANDIDATES)[-_CANDIDATES:]]
        rows, cols = np.divmod(bright, width)
        inside = (rows >= _HALF) & (rows < height - _HALF) & (cols >= _HALF)
        inside &= cols < width - _HALF
        rows, cols = rows[inside], cols[inside]
        boxes = _clean_boxes(projections, rows, cols)
        light = boxes.sum(axis=(1, 2))
        box_noise = sky.noise * (2 * _HALF + 1)
        good = (light > _SIGMAS * box_noise) & (light > _STARLIKE * boxes[:, _HALF, _HALF])
        defect_rows, defect_cols, _ = projections.corrections
        if defect_rows.size:
            marked = np.zeros(image.shape, dtype=bool)  # defects and masked pixels
            marked[defect_rows, defect_cols] = True
            good &= ~_box_pixels(marked, rows, cols).any(axis=(1, 2))
        rows, cols, light, boxes = rows[good], cols[good], light[good], boxes[good]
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
        return cls(rows[keep], cols[keep], light[keep], _centroids(boxes[keep]))

    def brightest(self, noise: float) -> float:
        """The brightest peak's box light over the box's noise (``noise``: a pixel's; 0: none)."""
        if self.light.size == 0 or not noise > 0:
            return 0.0
        return float(self.light.max() / (noise * (2 * _HALF + 1)))


def _box_pixels(image: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """The pixels of the box centred on each (row, col), all inside: (n, size, size)."""
    offsets = np.arange(-_HALF, _HALF + 1)
    return image[
        rows[:, None, None] + offsets[None, :, None], cols[:, None, None] + offsets[None, None, :]
    ]


def _clean_boxes(projections: Projections, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """The starlight of the box around each (row, col), all the background the projections
    took out taken out: (n, size, size), in float64."""
    boxes = Patches(rows - _HALF, cols - _HALF, 2 * _HALF + 1)
    return starlight_patches(projections, boxes, shared=False)


def _centroids(boxes: np.ndarray) -> np.ndarray:
    """Centroid (x, y) of the light in each box, from the box's middle: (n, 2)."""
    offsets = np.arange(-_HALF, _HALF + 1, dtype=np.float64)
    light = np.maximum(boxes.sum(axis=(1, 2)), 1e-300)
    x = np.einsum("nij,j->n", boxes, offsets) / light
    y = np.einsum("nij,i->n", boxes, offsets) / light
    return np.stack((x, y), axis=1)


def found_in(
    peaks: BrightPeaks,
    frame: Projections,
    shift: tuple[float, float],
    flux_ratio: float,
    matrix: np.ndarray | None = None,
) -> Stars:
    """How many of the peaks the frame shows where the motion puts them.

    ``shift`` is the motion at the frame centre and ``matrix`` (2x2, None: the
    identity) the turn and change of scale about it. Only peaks inside the frame
    after the motion, and expected there clearly (their light times
    ``flux_ratio`` well above the box noise), are asked for. A peak is found when
    its box holds a good share of the light expected, centred where it should be.
    """
    height, width = frame.pixels.shape
    x, y = shift
    if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(flux_ratio)) or flux_ratio <= 0:
        return Stars(known=peaks.rows.size)
    if matrix is None:
        matrix = np.eye(2)
    cx, cy = frame_centre((height, width))
    u, v = peaks.cols - cx, peaks.rows - cy
    at_x = cx + x + matrix[0, 0] * u + matrix[0, 1] * v  # where each peak pixel should be
    at_y = cy + y + matrix[1, 0] * u + matrix[1, 1] * v
    cols, rows = np.rint(at_x).astype(np.int64), np.rint(at_y).astype(np.int64)
    noise = frame.sky.noise
    expected = peaks.light * flux_ratio
    inside = (rows >= _HALF) & (rows < height - _HALF) & (cols >= _HALF) & (cols < width - _HALF)
    asked = inside & (expected > _EXPECTED_SIGMAS * noise * (2 * _HALF + 1))
    counts = {"known": peaks.rows.size, "inside": int(inside.sum())}
    if not asked.any():
        return Stars(**counts)
    boxes = _clean_boxes(frame, rows[asked], cols[asked])
    light = boxes.sum(axis=(1, 2))
    # the box moved by the fraction of a pixel the motion leaves moves the light's
    # centroid by as much (less for light spread flat over the box, by up to half a pixel)
    centre = _centroids(boxes)
    expected_x = peaks.centre[asked, 0] + at_x[asked] - cols[asked]
    expected_y = peaks.centre[asked, 1] + at_y[asked] - rows[asked]
    off = np.maximum(np.abs(centre[:, 0] - expected_x), np.abs(centre[:, 1] - expected_y))
    spread = _CENTROID_SPREAD * noise / np.maximum(light, 1e-300)
    found = light > np.maximum(_SHARE * expected[asked], 3.0 * noise * (2 * _HALF + 1))
    found &= light < _BRIGHTER * expected[asked] + 3.0 * noise * (2 * _HALF + 1)
    found &= off <= _PLACED + 3.0 * spread
    return Stars(int(found.sum()), int(found.size), **counts)


def stars_in_place(
    peaks: BrightPeaks,
    reference: Projections,
    frame: Projections,
    shift: tuple[float, float],
    flux_ratio: float,
    matrix: np.ndarray | None = None,
) -> tuple[Stars, Stars]:
    """The reference's brightest stars (``peaks``) found in the frame, and the frame's in it.

    The frame's own stars are looked for only when the reference's asked are fewer
    than `_SETTLED` (small or sparse frames): with that many of the reference's
    found in place the match is settled, and a satellite trail or an asteroid in
    the frame must not refuse it.
    """
    forward = found_in(peaks, frame, shift, flux_ratio, matrix)
    if forward.asked >= _SETTLED or not flux_ratio > 0:
        return forward, Stars()
    # the inverse motion: p = c + M^-1 (q - c - t)
    inverse = np.eye(2) if matrix is None else np.linalg.inv(matrix)
    back = -inverse @ np.asarray(shift, dtype=float)
    own = BrightPeaks.of(frame)
    return forward, found_in(own, reference, (back[0], back[1]), 1.0 / flux_ratio, inverse)
