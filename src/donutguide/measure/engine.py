"""The measurement on arrays: a reference's projections, matched to a frame's.

1. Both frames are reduced to clean projections (`projections`).
2. Each axis is correlated over the whole frame; the best few whole-pixel
   lags are kept (`correlate`).
3. A coarse 2-D check picks the pair of lags whose strips agree (`verify`).
4. Each axis is refined to sub-pixel on the sky both frames cover (`overlap`).
5. The result is judged: significance, uncertainty, 2-D agreement, and whether the
   reference's brightest stars are where the shift puts them (`stars`).
6. A frame refused for not lining up is measured once more without a band at its
   edges, where stars come in and go out; that answer must line up clearly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from donutguide.errors import InputError
from donutguide.measure.background import MIN_STRIPS
from donutguide.measure.correlate import AxisMatch, AxisReference
from donutguide.measure.options import MeasureOptions
from donutguide.measure.overlap import common_projections
from donutguide.measure.pixels import PixelMatch, PixelReference
from donutguide.measure.projections import Projections, project
from donutguide.measure.shift import Shift
from donutguide.measure.stars import BrightPeaks, found_fraction
from donutguide.measure.subpixel import fourier_shift
from donutguide.measure.verify import strip_agreement

__all__ = ["MIN_SIZE", "ProjectionReference"]

MIN_SIZE = 4
_REFINE_LAGS = 2
_FALLBACK_SIMILARITY = 0.7
_BRIGHTER = 2.0  # a match this much brighter than the reference is suspect
_REFINE_EDGE = 8
_REFINE_STEPS = 2
_REFINE_TOLERANCE = 0.02  # px: a cut this far off changes the result by < 1e-3 px
_INNER_LEAST = 32  # px: a frame less its edge band must keep at least this much
_PEAKS_ASKED = 4  # the pixel-level check speaks when this many bright peaks can be looked at
_PEAKS_FOUND = 0.5  # and then at least this share of them must be found
_PIXELS_AGREE = 2.0  # px: the pixels' answer is kept when within this of the projections'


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


@dataclass(frozen=True)
class _Reduced:
    """A reference's projections and their spectra, ready to be matched."""

    projections: Projections
    x: AxisReference
    y: AxisReference

    @classmethod
    def of(cls, projections: Projections, options: MeasureOptions) -> _Reduced:
        axis = (options.max_shift, options.estimator, options.lowpass)
        return cls(
            projections,
            AxisReference(projections.x, projections.noise_x, *axis),
            AxisReference(projections.y, projections.noise_y, *axis),
        )


def _union(excluded, invalid: np.ndarray, width: int):
    """Excluded pixels as (rows, cols): the user's and those at flat ``invalid``."""
    rows, cols = np.divmod(invalid, width)
    if excluded is not None:
        flat = np.union1d(excluded[0] * width + excluded[1], invalid)
        rows, cols = np.divmod(flat, width)
    return rows, cols


class ProjectionReference:
    """A reference frame reduced to what matching needs (arrays only, no I/O).

    Parameters
    ----------
    image : ndarray, shape (height, width)
        Reference pixels; a copy is kept.
    options : MeasureOptions
        How shifts are measured.
    excluded : (rows, cols) or None
        Pixels left out of every frame, as index arrays into ``image``.
    """

    def __init__(
        self, image: np.ndarray, options: MeasureOptions, excluded=None, *, edges: bool = True
    ):
        _check_pixels(image, "the reference")
        self.shape = image.shape
        self.options = options
        self.excluded = excluded
        self._image = np.array(image)
        self._reduced = _Reduced.of(project(self._image, options, excluded), options)
        self._edges = edges  # whether a refused frame is tried again without its edges
        self._inner: tuple[int, ProjectionReference] | None = None
        self._peaks: BrightPeaks | None = None  # found at the first measurement
        self._pixels: PixelReference | None = None  # made at the first measurement

    @property
    def projections(self) -> Projections:
        """The reference's projections."""
        return self._reduced.projections

    @property
    def signal_to_noise(self) -> float:
        """Star signal over noise in the reference's projections (the weaker axis).

        The energy of each projection beyond what its noise explains, over the
        noise's: about 0 for an empty or clouded-out frame, hundreds for a field
        of stars. A guider refuses references below ~1.
        """
        ratios = []
        for values, noise in (
            (self.projections.x, self.projections.noise_x),
            (self.projections.y, self.projections.noise_y),
        ):
            centred = values - values.mean()
            expected = values.size * noise**2
            ratios.append(float((centred @ centred - expected) / max(expected, 1e-300)))
        return min(ratios)

    def measure(self, image: np.ndarray) -> Shift:
        """Return the motion of the stars of ``image`` relative to the reference."""
        _check_pixels(image, "the frame")
        if image.shape != self.shape:
            msg = (
                f"the frame has shape {image.shape} but the reference has {self.shape}: "
                "frames must be the same size as the reference (same binning and sub-frame)"
            )
            raise InputError(msg)
        frame = project(image, self.options, self.excluded)
        reduced = self._reduced
        if not np.array_equal(frame.invalid, reduced.projections.invalid):
            # NaN pixels that differ: leave them out of both, as a mask would be
            invalid = np.union1d(frame.invalid, reduced.projections.invalid)
            excluded = _union(self.excluded, invalid, self.shape[1])
            reduced = _Reduced.of(project(self._image, self.options, excluded), self.options)
            frame = project(image, self.options, excluded)
        shift = self._match(reduced, frame)
        if shift.ok or not self._edges or not _edges_may_explain(shift, self.options):
            return shift
        return self._without_edges(image, shift)

    def _without_edges(self, image: np.ndarray, refused: Shift) -> Shift:
        """Measure again without a band at every edge; keep the refusal unless trusted.

        What enters or leaves at the edges is in the frame's projections but not in
        the reference's: a bright star coming in can outweigh the whole field (the
        original program ignores a border for this reason). The band is as wide as the
        largest shift searched, at most an eighth of the frame; the search again goes
        no further than the largest shift (or the band, when none is set), and the
        answer must line up clearly in 2-D and hold no more than twice the reference's
        starlight.
        """
        inner = self._inner_reference()
        if inner is None:
            return refused
        band, reference = inner
        retried = reference.measure(image[band:-band, band:-band])
        # a second chance must agree clearly, as a fallback candidate must, and with the
        # edges gone the frame should hold no more light than the reference (clouds: less)
        clear = (
            retried.ok
            and retried.similarity >= _FALLBACK_SIMILARITY
            and retried.flux_ratio <= _BRIGHTER
        )
        return retried if clear else refused

    def _inner_reference(self) -> tuple[int, ProjectionReference] | None:
        """The reference less its edge band (made once), or None when too small."""
        if self._inner is None:
            reach = self.options.max_shift
            band = int(min(min(self.shape) // 8, math.inf if reach is None else math.ceil(reach)))
            if band < 1 or min(self.shape) - 2 * band < _INNER_LEAST:
                self._edges = False
                return None
            excluded = None
            if self.excluded is not None:
                rows, cols = self.excluded
                inside = (rows >= band) & (rows < self.shape[0] - band)
                inside &= (cols >= band) & (cols < self.shape[1] - band)
                excluded = (rows[inside] - band, cols[inside] - band)
            image = self._image[band:-band, band:-band]
            # no wider search than the band explains: far shifts leave too little in common
            options = replace(self.options, max_shift=band if reach is None else reach)
            self._inner = (band, ProjectionReference(image, options, excluded, edges=False))
        return self._inner

    def _match(self, reduced: _Reduced, frame: Projections) -> Shift:
        found_x = reduced.x.correlate(frame.x, frame.noise_x)
        found_y = reduced.y.correlate(frame.y, frame.noise_y)
        start_x, start_y, similarity = self._choose(
            reduced.projections, frame, found_x.candidates, found_y.candidates
        )
        first = (
            _first_guess(reduced.x, found_x, start_x, frame.noise_x),
            _first_guess(reduced.y, found_y, start_y, frame.noise_y),
        )
        along_x, along_y = self._refine(reduced, frame, *first)
        along_x = replace(along_x, significance=found_x.significance)
        along_y = replace(along_y, significance=found_y.significance)
        pixel = self._on_pixels(reduced, frame, along_x, along_y)
        turn = (0.0, 1.0) if pixel is None else (pixel.rotation, pixel.scale)
        if pixel is not None:
            along_x = replace(along_x, shift=pixel.x, sigma=pixel.sigma_x)
            along_y = replace(along_y, shift=pixel.y, sigma=pixel.sigma_y)
        reason = self._reason(along_x, along_y, similarity)
        if not reason:
            matrix = None if pixel is None else pixel.matrix
            reason = self._stars_in_place(frame, along_x, along_y, matrix)
        x, y = self._at_guide_point(along_x.shift, along_y.shift, pixel)
        return Shift(
            x=x,
            y=y,
            ok=not reason,
            reason=reason,
            sigma_x=along_x.sigma,
            sigma_y=along_y.sigma,
            significance_x=along_x.significance,
            significance_y=along_y.significance,
            flux_ratio=0.5 * (along_x.amplitude + along_y.amplitude),
            similarity=similarity,
            defects=frame.defects,
            rotation=turn[0],
            scale=turn[1],
        )

    def _refine(self, reduced: _Reduced, frame: Projections, start_x: float, start_y: float):
        """Sub-pixel shifts from the projections of the sky both frames cover.

        Each round cuts both frames to their common sky at the current shift:
        across each projection by weighting the boundary rows (columns), along
        it by moving the frame's projection back by the sub-pixel part before
        cutting at whole pixels. A star cut by the edge of the overlap is then
        cut the same way in both. From a good first guess one round is enough;
        a second is made when the first moved the shift by more than a little.
        """
        shift = [float(start_x), float(start_y)]
        noise = (reduced.projections.sky.noise, frame.sky.noise)
        matches = [None, None]
        for _ in range(_REFINE_STEPS):
            both = common_projections(reduced.projections, frame, *shift)
            steps = []
            for axis, (reference, projection, seen_reference, seen_frame) in enumerate(both):
                other = both[1 - axis][2]
                across = other.stop - other.start
                whole = int(np.rint(shift[axis]))
                if shift[axis] != whole:
                    projection = fourier_shift(projection, whole - shift[axis])
                cut = AxisReference(
                    reference[seen_reference],
                    noise[0] * np.sqrt(across),
                    _REFINE_LAGS,
                    self.options.estimator,
                    self.options.lowpass,
                    edge=_REFINE_EDGE,
                    search=False,
                )
                match = cut.refine_near_zero(projection[seen_frame], noise[1] * np.sqrt(across))
                if not np.isfinite(match.shift):
                    return match, match
                shift[axis] += match.shift
                matches[axis] = match
                steps.append(abs(match.shift))
            if max(steps) < _REFINE_TOLERANCE:
                break
        return tuple(replace(m, shift=s) for m, s in zip(matches, shift, strict=True))

    def _at_guide_point(self, x: float, y: float, pixel: PixelMatch | None) -> tuple[float, float]:
        """The motion at the option's guide point, from that at the centre and the turn."""
        point = self.options.guide_point
        if point is None or pixel is None:
            return x, y
        height, width = self.shape
        offset = np.array(point, dtype=float) - (0.5 * (width - 1), 0.5 * (height - 1))
        extra = pixel.matrix @ offset - offset
        return x + float(extra[0]), y + float(extra[1])

    def _on_pixels(
        self, reduced: _Reduced, frame: Projections, along_x: AxisMatch, along_y: AxisMatch
    ) -> PixelMatch | None:
        """The projections' shift refined on the pixels near stars, or None.

        None when the option asks for no refinement, when no tile of the reference
        carries starlight where the frame has it, or when the fit does not converge
        within 2 px of the projections' answer (compared on the tiles' mean motion,
        which is what the projections see): the projections' answer stands.
        """
        if self.options.refine != "pixels":
            return None
        if reduced is self._reduced:
            if self._pixels is None:
                self._pixels = PixelReference(reduced.projections)
            pixels = self._pixels
        else:  # NaN pixels that differ from the reference's: made for this frame
            pixels = PixelReference(reduced.projections)
        match = pixels.refine(frame, (along_x.shift, along_y.shift))  # at the centre
        if match is None or not match.converged:
            return None
        plain_x, plain_y = match.plain  # the mean motion, as the projections see it
        moved = max(abs(plain_x - along_x.shift), abs(plain_y - along_y.shift))
        return match if moved <= _PIXELS_AGREE else None

    def _choose(self, reference: Projections, frame: Projections, xs, ys) -> tuple[int, int, float]:
        """The pair of candidate lags whose 2-D check agrees best.

        The highest peaks are tried first; the others only when those fail the
        check, so the common case costs one check. A pair found that way is kept
        only if it agrees clearly (similarity >= 0.7).
        """
        best = (int(xs[0]), int(ys[0]))
        best_similarity = _similarity(reference, frame, *best)
        if not best_similarity < self.options.min_similarity:
            return (*best, best_similarity)
        for x in xs:
            for y in ys:
                similarity = _similarity(reference, frame, float(x), float(y))
                if similarity > best_similarity:
                    best, best_similarity = (int(x), int(y)), similarity
        if best_similarity < _FALLBACK_SIMILARITY:
            # a pair found only after the best peaks failed must agree clearly, or the
            # match is ambiguous (dense fields, large shifts): report it as not agreeing
            best_similarity = min(best_similarity, self.options.min_similarity - 1e-3)
        return (*best, best_similarity)

    @property
    def peaks(self) -> BrightPeaks:
        """The reference's brightest star-like peaks, brightest first (found once)."""
        if self._peaks is None:
            reference = self._reduced.projections
            rows, cols, _ = reference.corrections
            self._peaks = BrightPeaks.of(reference.pixels, reference.sky, (rows, cols))
        return self._peaks

    def _stars_in_place(
        self, frame: Projections, along_x: AxisMatch, along_y: AxisMatch, matrix=None
    ) -> str:
        """Why the shift fails the pixel-level check (`donutguide.measure.stars`), or ''.

        ``matrix``: the turn and change of scale about the centre measured on the pixels.
        """
        ratio = 0.5 * (along_x.amplitude + along_y.amplitude)
        share, asked = found_fraction(
            self.peaks,
            frame.pixels,
            frame.sky,
            (along_x.shift, along_y.shift),
            ratio,
            matrix,
        )
        if asked < _PEAKS_ASKED or not share < _PEAKS_FOUND:
            return ""
        return (
            f"the reference's brightest stars are not where the shift puts them (found "
            f"{round(share * asked)} of {asked}, need {_PEAKS_FOUND:.0%}): another field?"
        )

    def _reason(self, along_x: AxisMatch, along_y: AxisMatch, similarity: float) -> str:
        """Say why the measurement must not be used, or return ''."""
        options = self.options
        reasons = []
        for name, axis in (("x", along_x), ("y", along_y)):
            if axis.reason:
                reasons.append(f"{name}: {axis.reason}")
            elif axis.significance < options.min_significance:
                reasons.append(
                    f"{name}: no clear correlation peak (significance "
                    f"{_against(axis.significance, options.min_significance, 1)}, "
                    f"need {options.min_significance:g}): no stars, another field, "
                    "or thick cloud"
                )
            elif not axis.amplitude > 0:
                reasons.append(f"{name}: the frame does not resemble the reference")
            elif not axis.sigma <= options.max_sigma:
                reasons.append(
                    f"{name}: too uncertain (±{_against(axis.sigma, options.max_sigma)} px, limit "
                    f"{options.max_sigma:g} px): too little starlight"
                    f" (flux ratio {axis.amplitude:.2f})"
                )
        brighter = max(along_x.amplitude, along_y.amplitude)
        if not reasons and brighter > _BRIGHTER and similarity < _FALLBACK_SIMILARITY:
            reasons.append(
                f"the matched sky holds {brighter:.1f}x the reference's starlight but the stars "
                f"line up only weakly in 2-D (similarity {similarity:.2f}; with more than "
                f"{_BRIGHTER:g}x it must be >= {_FALLBACK_SIMILARITY:g}): a wrong match?"
            )
        if not reasons and similarity < options.min_similarity:
            reasons.append(
                f"the frame's stars do not line up with the reference's in 2-D (similarity "
                f"{_against(similarity, options.min_similarity)}, need "
                f"{options.min_similarity:g}): another field?"
            )
        if not reasons and not (math.isfinite(along_x.shift) and math.isfinite(along_y.shift)):
            reasons.append("the shift is not a finite number")
        return "; ".join(reasons)


def _edges_may_explain(shift: Shift, options: MeasureOptions) -> bool:
    """Whether a refusal could come from what crossed the frame's edges.

    The stars not lining up in 2-D, or a peak that would not refine: yes. Too
    little starlight or no peak at all (cloud, an empty frame): no, a smaller
    frame would only hold less.
    """
    if not (math.isfinite(shift.x) and math.isfinite(shift.y)):
        return True
    return not shift.similarity >= options.min_similarity or "wrong match" in shift.reason


def _first_guess(axis: AxisReference, found, start: int, noise: float) -> float:
    """The sub-pixel peak of the whole-frame correlation, or ``start`` if it fails."""
    guess = axis.refine(found, start, noise).shift
    return guess if np.isfinite(guess) and abs(guess - start) <= 1.0 else float(start)


def _similarity(reference: Projections, frame: Projections, x: float, y: float) -> float:
    """The smaller strip agreement of the two axes (NaN for too few strips)."""
    if min(reference.strips_x.shape[0], reference.strips_y.shape[0]) < MIN_STRIPS:
        return float("nan")
    agreements = []
    for strips, along, across, width in (
        ("strips_x", x, y, "strip_height"),
        ("strips_y", y, x, "block_width"),
    ):
        strip = getattr(reference, width)
        noise = (
            reference.sky.noise * np.sqrt(strip),
            frame.sky.noise * np.sqrt(getattr(frame, width)),
        )
        agreements.append(
            strip_agreement(
                getattr(reference, strips), getattr(frame, strips), along, across, strip, noise
            )
        )
    return min(agreements)


def _against(value: float, limit: float, fewest: int = 2) -> str:
    """``value`` with the fewest decimals (at least ``fewest``) that do not print it as ``limit``.

    0.499 against a limit of 0.5 is "0.499", not "0.50".
    """
    for digits in range(fewest, 7):
        text = f"{value:.{digits}f}"
        if float(text) != float(f"{limit:g}"):
            return text
    return f"{value:.{fewest}f}"  # equal to the limit (or not a number)
