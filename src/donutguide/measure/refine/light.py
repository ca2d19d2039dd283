"""The motion of one star's light, for a star whose shape changed between the frames.

A shift of two images of the same shape is well defined; when the shape changed (a
defocused star's donut, its ring brighter on one side in the frame than in the
reference), the fits that line up its edges (the pixels, the projections' peaks) each
weight the ring's parts differently and disagree by up to a few pixels, and the
fit on the pixels does not settle. The motion of such a star is that of its light's
centroid: background-subtracted light above a threshold, weighted by itself.

The centroid is taken inside several isophotes (thresholds of `_LEVELS` times the
sky noise). Had the star only moved, every isophote's centroid would move alike;
a change of shape moves the bright inner light and the faint outer light
differently. The projections' answer weights the light otherwise again (by its
own profile): half the distance between the two is the shape change's part of the
uncertainty, beside the noise's and the isophotes' spread. Only a frame pair whose
light above each isophote is one patch (`_ONE_PATCH` of it connected), away from the
edges in both, is measured this way: in a field of stars, stars cross the edges and
the centroid means nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from donutguide.measure.coarse.correlate import AxisMatch

__all__ = ["LightMotion", "light_motion", "with_projections"]

_LEVELS = (5.0, 10.0, 20.0, 40.0)  # sky-noise sigmas: the isophotes whose light is centred
_ONE_PATCH = 0.9  # the largest connected patch holds at least this share of the light
_EDGE = 2  # px: the patch keeps this far from every edge of the frame
_LEAST_PIXELS = 9  # the patch covers at least this many pixels at every isophote
_AGREE = 2.0  # px: the light's motion must lie within this of the projections' answer


@dataclass(frozen=True)
class LightMotion:
    """The motion of a star's light centroid, and its uncertainty.

    Attributes
    ----------
    x, y : float
        Motion of the light's centroid, frame less reference (pixels).
    sigma_x, sigma_y : float
        One-sigma uncertainty: the noise's and the spread of the isophotes' motions.
    flux_ratio : float
        The frame's light in the patch over the reference's (lowest isophote).
    """

    x: float
    y: float
    sigma_x: float
    sigma_y: float
    flux_ratio: float


@dataclass(frozen=True)
class _Centroid:
    x: float
    y: float
    variance_x: float  # of x and y from the sky noise
    variance_y: float
    flux: float


def _centroid(clean: np.ndarray, noise: float, level: float) -> _Centroid | None:
    """The centroid of the light above ``level`` noise sigmas in its largest patch, or None
    when that patch holds too little of it, is too small or touches an edge."""
    above = clean > level * noise
    labels, count = ndimage.label(above)
    if count == 0:
        return None
    light = ndimage.sum_labels(clean, labels, np.arange(1, count + 1))
    best = int(np.argmax(light))
    if not light[best] >= _ONE_PATCH * float(light.sum()):
        return None
    box = ndimage.find_objects((labels == best + 1).astype(np.int8))[0]
    height, width = clean.shape
    if box[0].start < _EDGE or box[1].start < _EDGE:
        return None
    if box[0].stop > height - _EDGE or box[1].stop > width - _EDGE:
        return None
    patch = labels[box] == best + 1
    if patch.sum() < _LEAST_PIXELS:
        return None
    weights = np.where(patch, clean[box], 0.0)
    flux = float(weights.sum())
    rows, cols = np.indices(patch.shape)
    x = float((weights * cols).sum()) / flux
    y = float((weights * rows).sum()) / flux
    variance_x = noise**2 * float(((cols - x) ** 2)[patch].sum()) / flux**2
    variance_y = noise**2 * float(((rows - y) ** 2)[patch].sum()) / flux**2
    return _Centroid(x + box[1].start, y + box[0].start, variance_x, variance_y, flux)


def light_motion(
    reference: np.ndarray, frame: np.ndarray, noise: tuple[float, float]
) -> LightMotion | None:
    """The motion of the one star's light from ``reference`` to ``frame``, or None.

    Parameters
    ----------
    reference, frame : ndarray, shape (height, width)
        Both frames less their sky (cleaned).
    noise : (float, float)
        The sky noise of one pixel of the reference and of the frame.

    Returns
    -------
    LightMotion or None
        None where either frame's light, at any isophote, is not one patch away from
        the edges (a field of stars, a star at the edge, no star).
    """
    if not all(value > 0 for value in noise):
        return None
    motions, variances, ratio = [], [], math.nan
    for level in _LEVELS:
        before = _centroid(reference, noise[0], level)
        after = _centroid(frame, noise[1], level)
        if before is None or after is None:
            return None
        motions.append((after.x - before.x, after.y - before.y))
        variances.append(
            (before.variance_x + after.variance_x, before.variance_y + after.variance_y)
        )
        if math.isnan(ratio):
            ratio = after.flux / before.flux
    motions = np.array(motions)
    noise_part = np.array(variances).max(axis=0)
    shape_part = np.var(motions, axis=0, ddof=1)  # the isophotes' motions scatter
    sigma = np.sqrt(noise_part + shape_part)
    x, y = np.median(motions, axis=0)
    return LightMotion(float(x), float(y), float(sigma[0]), float(sigma[1]), float(ratio))


def with_projections(
    light: LightMotion, along_x: AxisMatch, along_y: AxisMatch
) -> tuple[AxisMatch, AxisMatch] | None:
    """The light's motion along each axis, its uncertainty widened by the shape change.

    The shape change's part is half the distance to the projections' answer
    (``along_x``, ``along_y``): the motion of a changed shape is known no better than
    the spread of two ways of weighting its light. None when the two lie more than
    `_AGREE` px apart on either axis (a lone star cannot be told from another).
    """
    answers = []
    for value, sigma, along in (
        (light.x, light.sigma_x, along_x),
        (light.y, light.sigma_y, along_y),
    ):
        apart = abs(value - along.shift)
        if not apart <= _AGREE:
            return None
        widened = math.hypot(sigma, along.sigma, 0.5 * apart)
        answers.append(AxisMatch(value, widened, along.significance, along.amplitude))
    return answers[0], answers[1]
