"""The measurement on arrays: a reference's projections, matched to a frame's."""

from __future__ import annotations

import math

import numpy as np

from donutguide.errors import InputError
from donutguide.measure.background import MIN_STRIPS
from donutguide.measure.correlate import AxisMatch, AxisReference
from donutguide.measure.options import MeasureOptions
from donutguide.measure.projections import Projections, project
from donutguide.measure.shift import Shift
from donutguide.measure.verify import strip_agreement

__all__ = ["MIN_SIZE", "ProjectionReference"]

MIN_SIZE = 4


def _check_pixels(image: np.ndarray, what: str) -> None:
    if image.ndim != 2:
        msg = f"{what} must be a 2-D image, got an array of shape {image.shape}"
        raise InputError(msg)
    if min(image.shape) < MIN_SIZE:
        msg = f"{what} must be at least {MIN_SIZE}×{MIN_SIZE} pixels, got shape {image.shape}"
        raise InputError(msg)
    if image.dtype.kind not in "uifb":
        msg = f"{what} must hold integer or float pixels, got dtype {image.dtype}"
        raise InputError(msg)


class ProjectionReference:
    """A reference frame reduced to what matching needs (arrays only, no I/O).

    Parameters
    ----------
    image : ndarray, shape (height, width)
        Reference pixels (a view is fine; nothing is copied or modified).
    options : MeasureOptions
        How shifts are measured.
    excluded : (rows, cols) or None
        Pixels left out of every frame, as index arrays into ``image``.
    """

    def __init__(self, image: np.ndarray, options: MeasureOptions, excluded=None):
        _check_pixels(image, "the reference")
        self.shape = image.shape
        self.options = options
        self.excluded = excluded
        projections = project(image, options, excluded)
        axis = (options.max_shift, options.estimator, options.lowpass)
        self.x = AxisReference(projections.x, projections.noise_x, *axis)
        self.y = AxisReference(projections.y, projections.noise_y, *axis)
        self.projections = projections

    def measure(self, image: np.ndarray) -> Shift:
        """Return the motion of the stars of ``image`` relative to the reference."""
        _check_pixels(image, "the frame")
        if image.shape != self.shape:
            msg = (
                f"the frame has shape {image.shape} but the reference has {self.shape}: "
                "frames must be the same size as the reference (same binning and sub-frame)"
            )
            raise InputError(msg)
        projections = project(image, self.options, self.excluded)
        found_x = self.x.correlate(projections.x)
        found_y = self.y.correlate(projections.y)
        start_x, start_y, similarity = self._choose(
            projections, found_x.candidates, found_y.candidates
        )
        along_x = self.x.refine(found_x, start_x, projections.noise_x)
        along_y = self.y.refine(found_y, start_y, projections.noise_y)
        if start_x != found_x.candidates[0] or start_y != found_y.candidates[0]:
            similarity = self._similarity(projections, along_x.shift, along_y.shift)
        reason = self._reason(along_x, along_y, similarity)
        return Shift(
            x=along_x.shift,
            y=along_y.shift,
            ok=not reason,
            reason=reason,
            sigma_x=along_x.sigma,
            sigma_y=along_y.sigma,
            significance_x=along_x.significance,
            significance_y=along_y.significance,
            flux_ratio=0.5 * (along_x.amplitude + along_y.amplitude),
            similarity=similarity,
            defects=projections.defects,
        )

    def _choose(self, frame: Projections, xs: np.ndarray, ys: np.ndarray) -> tuple[int, int, float]:
        """The pair of candidate lags whose 2-D check agrees best.

        The highest peaks are tried first; the others only when those fail the
        check, so the common case costs one check.
        """
        best = (int(xs[0]), int(ys[0]))
        best_similarity = self._similarity(frame, *best)
        if not best_similarity < self.options.min_similarity:
            return (*best, best_similarity)
        for x in xs:
            for y in ys:
                similarity = self._similarity(frame, float(x), float(y))
                if similarity > best_similarity:
                    best, best_similarity = (int(x), int(y)), similarity
        return (*best, best_similarity)

    def _similarity(self, frame: Projections, x: float, y: float) -> float:
        """The smaller strip agreement of the two axes (NaN for too few strips)."""
        reference = self.projections
        if min(reference.strips_x.shape[0], reference.strips_y.shape[0]) < MIN_STRIPS:
            return float("nan")
        along_x = strip_agreement(
            reference.strips_x,
            frame.strips_x,
            x,
            y,
            reference.strip_height,
            (
                reference.noise * np.sqrt(reference.strip_height),
                frame.noise * np.sqrt(frame.strip_height),
            ),
        )
        along_y = strip_agreement(
            reference.strips_y,
            frame.strips_y,
            y,
            x,
            reference.block_width,
            (
                reference.noise * np.sqrt(reference.block_width),
                frame.noise * np.sqrt(frame.block_width),
            ),
        )
        return min(along_x, along_y)

    def _reason(self, along_x: AxisMatch, along_y: AxisMatch, similarity: float) -> str:
        """Say why the measurement must not be used, or return ''."""
        reasons = []
        for name, axis in (("x", along_x), ("y", along_y)):
            if axis.reason:
                reasons.append(f"{name}: {axis.reason}")
            elif axis.significance < self.options.min_significance:
                reasons.append(
                    f"{name}: no clear correlation peak (significance {axis.significance:.1f}, "
                    f"need {self.options.min_significance:g}): no stars, another field, "
                    "or thick cloud"
                )
            elif not axis.amplitude > 0:
                reasons.append(f"{name}: the frame does not resemble the reference")
            elif not axis.sigma <= self.options.max_sigma:
                reasons.append(
                    f"{name}: too uncertain (±{axis.sigma:.2f} px, limit "
                    f"{self.options.max_sigma:g} px): too little starlight"
                    f" (flux ratio {axis.amplitude:.2f})"
                )
        if not reasons and similarity < self.options.min_similarity:
            reasons.append(
                f"the frame's stars do not line up with the reference's in 2-D (similarity "
                f"{similarity:.2f}, need {self.options.min_similarity:g}): another field?"
            )
        if not reasons and not (math.isfinite(along_x.shift) and math.isfinite(along_y.shift)):
            reasons.append("the shift is not a finite number")
        return "; ".join(reasons)
