"""The guide star's light in one frame: PHD2's StarMass, SNR and HFD.

A science-frame guider measures the whole field, but imaging programs watch one
star's numbers (PHD2's ``GuideStep`` fields): this is the reference's brightest
star, found in each frame where the shift puts it. In a box around it the sky is
the median of the box's edge and its noise their spread (MAD); the star is the
pixels more than three noise sigmas above the sky, when a 3 x 3 patch stands six
sigmas out of the noise (else there is no star). ``mass`` is their light above
the sky (ADU), ``snr`` that light over the noise of so many pixels, ``hfd`` the
half-flux diameter as PHD2 takes it: twice the distance from the light's centroid
within which half the light lies, the star's pixels taken nearest first and the
distance interpolated between the two about the half (px).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import uniform_filter

from donutguide.guide.events import GuideStar
from donutguide.measure.shift import Shift
from donutguide.measure.statistics import median, robust_spread

__all__ = ["guide_star", "measure_star"]

_HALF = 24  # px: the box is (2 * _HALF + 1) square, room for a defocused star
_SIGMAS = 3.0
_FOUND = 6.0  # sigmas of a 3 x 3 patch's light: a star is there


def measure_star(image: np.ndarray, at: tuple[float, float]) -> GuideStar | None:
    """The star's mass, SNR and HFD in a box about ``at`` (x, y); None for no star there
    (the box off the frame, or nothing above the noise)."""
    x, y = at
    if not (math.isfinite(x) and math.isfinite(y)):
        return None
    col, row = round(x), round(y)
    top, left = max(row - _HALF, 0), max(col - _HALF, 0)
    box = np.asarray(image[top : row + _HALF + 1, left : col + _HALF + 1], dtype=np.float64)
    if box.shape[0] < 5 or box.shape[1] < 5:
        return None
    edge = np.concatenate([box[0], box[-1], box[1:-1, 0], box[1:-1, -1]])
    edge = edge[np.isfinite(edge)]
    if edge.size == 0:
        return None
    sky = median(edge)
    noise = robust_spread(edge)
    light = np.nan_to_num(box - sky, nan=0.0)
    noise = max(noise, 1e-12)
    if uniform_filter(light, 3, mode="constant").max() * 3.0 < _FOUND * noise:
        return None  # no 3 x 3 patch stands out of the noise: sky alone
    star = light > _SIGMAS * noise
    if not star.any():
        return None
    mass = float(light[star].sum())
    rows, cols = np.nonzero(star)
    weights = light[star]
    cy, cx = np.average(rows, weights=weights), np.average(cols, weights=weights)
    hfd = 2.0 * _half_light_radius(np.hypot(rows - cy, cols - cx), weights)
    snr = mass / (noise * math.sqrt(star.sum()))
    return GuideStar(mass=mass, snr=snr, hfd=hfd)


def _half_light_radius(radii: np.ndarray, light: np.ndarray) -> float:
    """The radius within which half of ``light`` lies (pixels at ``radii``)."""
    if radii.size == 1:
        return 0.25  # one pixel: a hot pixel more than a star, as PHD2 takes it
    order = np.argsort(radii, kind="stable")
    radii, cumulative = radii[order], np.cumsum(light[order])
    half = 0.5 * cumulative[-1]
    i = int(np.searchsorted(cumulative, half, side="right"))
    inner_r, inner_m = (radii[i - 1], cumulative[i - 1]) if i > 0 else (0.0, 0.0)
    outer_r, outer_m = radii[i], cumulative[i]
    if outer_m <= inner_m:
        return float(outer_r)
    return float(inner_r + (outer_r - inner_r) * (half - inner_m) / (outer_m - inner_m))


def guide_star(image: np.ndarray, stars: tuple[tuple[float, float], ...], shift: Shift | None):
    """The guide star (the first of the reference's ``stars``) measured in ``image``,
    where ``shift`` moved it (at its place in the reference when the shift is unknown);
    None when there is no star to measure."""
    if not stars:
        return None
    x, y = stars[0]
    if shift is not None and math.isfinite(shift.x) and math.isfinite(shift.y):
        x, y = x + shift.x, y + shift.y
    return measure_star(image, (x, y))
