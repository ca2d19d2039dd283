"""The measurement on arrays: a reference's projections, matched to a frame's."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from donutguide.errors import InputError
from donutguide.measure.background import MIN_STRIPS
from donutguide.measure.correlate import AxisMatch, AxisReference
from donutguide.measure.options import MeasureOptions
from donutguide.measure.overlap import common_projections
from donutguide.measure.projections import Projections, project
from donutguide.measure.shift import Shift
from donutguide.measure.subpixel import fourier_shift
from donutguide.measure.verify import strip_agreement

__all__ = ["MIN_SIZE", "ProjectionReference"]

MIN_SIZE = 4
_REFINE_LAGS = 2
_REFINE_EDGE = 8
_REFINE_STEPS = 3
_REFINE_TOLERANCE = 2e-4
_KEPT_OVERLAPS = 8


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
        self._overlaps: dict = {}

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
        found_x = self.x.correlate(projections.x, projections.noise_x)
        found_y = self.y.correlate(projections.y, projections.noise_y)
        start_x, start_y, similarity = self._choose(
            projections, found_x.candidates, found_y.candidates
        )
        along_x, along_y = self._refine(projections, start_x, start_y)
        along_x = replace(along_x, significance=found_x.significance)
        along_y = replace(along_y, significance=found_y.significance)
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

    def _refine(
        self, frame: Projections, start_x: int, start_y: int
    ) -> tuple[AxisMatch, AxisMatch]:
        """Sub-pixel shifts from the projections of the sky both frames cover."""
        along_x, along_y = common_projections(self.projections, frame, start_x, start_y)
        rows, cols = along_y[2].stop - along_y[2].start, along_x[2].stop - along_x[2].start
        return (
            self._refine_axis(*along_x, start_x, rows, frame.sky.noise),
            self._refine_axis(*along_y, start_y, cols, frame.sky.noise),
        )

    def _refine_axis(self, reference, frame, seen_reference, seen_frame, start, across, noise):
        """Refine one axis: correlate, move the frame back by what is found, repeat.

        Moving the frame's projection by the sub-pixel part before cutting it
        makes the cut fall at the same place on the sky in both: a star cut by
        the edge of the overlap is then cut the same way.
        """
        axis = AxisReference(
            reference[seen_reference],
            self.projections.sky.noise * np.sqrt(across),
            _REFINE_LAGS,
            self.options.estimator,
            self.options.lowpass,
            edge=_REFINE_EDGE,
        )
        residual, moved = 0.0, frame
        for _ in range(_REFINE_STEPS):
            match = axis.refine_near_zero(moved[seen_frame], noise * np.sqrt(across))
            if not np.isfinite(match.shift):
                break
            residual += match.shift
            if abs(match.shift) < _REFINE_TOLERANCE:
                break
            moved = fourier_shift(frame, -residual)
        return replace(match, shift=start + residual if np.isfinite(match.shift) else match.shift)

    def _overlap_reference(self, reference, seen: slice, across: int) -> AxisReference:
        """The reference projection over an overlap, kept for the next frames.

        A guided series keeps the same whole-pixel shift for many frames, so
        the same overlap comes back again and again.
        """
        key = (reference.size, seen.start, seen.stop, across, float(reference[seen.start]))
        axis = self._overlaps.get(key)
        if axis is None:
            axis = AxisReference(
                reference[seen],
                self.projections.sky.noise * np.sqrt(across),
                _REFINE_LAGS,
                self.options.estimator,
                self.options.lowpass,
                edge=_REFINE_EDGE,
            )
            if len(self._overlaps) >= _KEPT_OVERLAPS:
                self._overlaps.pop(next(iter(self._overlaps)))
            self._overlaps[key] = axis
        return axis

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
                reference.sky.noise * np.sqrt(reference.strip_height),
                frame.sky.noise * np.sqrt(frame.strip_height),
            ),
        )
        along_y = strip_agreement(
            reference.strips_y,
            frame.strips_y,
            y,
            x,
            reference.block_width,
            (
                reference.sky.noise * np.sqrt(reference.block_width),
                frame.sky.noise * np.sqrt(frame.block_width),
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
