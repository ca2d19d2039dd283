"""The measurement on arrays: a reference's projections, matched to a frame's.

A frame meets the stages of `donutguide.measure` (its sub-packages) in this order::

    frame (2-D pixels, any dtype)
      |
      v
    clean/    sums (one pass) -> sky -> defects -> background (fixed pattern)
      |       = Projections: clean X and Y projections, strips, sky, what was repaired;
      |         the frame's starlight (starlight.py) when a later stage asks for it
      v
    coarse/   correlate: each axis by FFT, no wrap-around -> the best whole-pixel lags,
      |       the pair whose strips line up (judge/agreement, choices.best_lags)
      v
    refine/   common_sky: each axis to sub-pixel on the sky both frames cover
      |       strips: the same from the strips, its scatter the uncertainty
      |       pixels (tiles, model, fit): the motion, turn and scale near the stars
      v
    judge/    verdict: trusted, or refused and why (stars: each frame's brightest
      |       stars where the motion puts them in the other)
      |
      +-- refused, or trusted but imprecise (choices.look_further):
      |     coarse/starfield  the motion most pairs of stars share, any turn
      |     coarse/two_d      a binned 2-D match (binned, unbinned)
      |     each refined and judged again; choices.stars_kept, choices.two_d_kept
      +-- refused for what crossed the edges (choices.edges_may_explain):
      |     measured again without a band at the edges (choices.clear)
      +-- refused as too uncertain, one star alone (a donut that changed shape):
      |     the light's centroid (light), the shape change in its uncertainty
      v
    Shift     x, y, sigma, rotation, scale, ok, reason, code

Every rule that chooses between two answers is in `judge.choices`; the medians,
the robust spread and the sandwich covariance they rest on in `statistics`. A
refusal with nothing to match says so: an empty reference, a frame or a reference
with no stars (`verdict.nothing_to_match`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from donutguide.errors import InputError
from donutguide.measure.clean.projections import Projections, project
from donutguide.measure.clean.starlight import starlight
from donutguide.measure.coarse.correlate import AxisMatch, AxisReference
from donutguide.measure.coarse.starfield import StarList, find_stars, match_stars
from donutguide.measure.coarse.two_d import two_d_evidence
from donutguide.measure.judge import choices
from donutguide.measure.judge.agreement import similarity
from donutguide.measure.judge.stars import BrightPeaks, Stars, stars_in_place
from donutguide.measure.judge.verdict import Evidence, judge, nothing_to_match
from donutguide.measure.options import MeasureOptions
from donutguide.measure.refine.common_sky import refine_on_common_sky
from donutguide.measure.refine.light import light_motion, with_projections
from donutguide.measure.refine.pixels import PixelMatch, PixelReference
from donutguide.measure.refine.strips import on_strips
from donutguide.measure.shift import Reason, Shift, frame_centre

__all__ = ["MIN_SIZE", "ProjectionReference"]

MIN_SIZE = 4
# no answer yet: what the match by stars, tried first, is weighed against
_NOT_YET = Shift(math.nan, math.nan, ok=False, reason="not measured yet", code=Reason.NO_PEAK)
_INNER_LEAST = 32  # px: a frame less its edge band must keep at least this much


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
        self._starlight: np.ndarray | None = None  # its starlight, made at the first 2-D match
        self._stars_found: StarList | None = None  # made at the first match by stars
        # what every measurement uses is made now, so the first costs what a later one does
        self._peaks = BrightPeaks.of(self.projections)
        self._pixels = PixelReference(self.projections) if self._refines else None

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
        shift = self._matched(reduced, frame)
        if choices.look_further(shift):
            shift = self._in_two_d(reduced, frame, shift)
        if not shift.ok and self._edges and choices.edges_may_explain(shift):
            shift = self._without_edges(image, shift)
        if shift.code is Reason.UNCERTAIN:
            shift = self._by_light(reduced, frame, shift)
        return shift if shift.ok else self._said_blank(shift, frame)

    def _matched(self, reduced: _Reduced, frame: Projections) -> Shift:
        """The projections' answer, or the stars' where `choices.stars_kept` takes it.

        A sparse faint field (`choices.stars_first`) is matched by its stars first, and
        the projections are tried only when that gives no precise trusted answer.
        """
        tried = reduced is self._reduced and self._sparse_faint
        early = self._by_stars(reduced, frame, _NOT_YET) if tried else _NOT_YET
        if early.ok and not choices.look_further(early):
            return early
        shift = self._match(reduced, frame)
        if not choices.look_further(shift):
            return shift
        return choices.stars_kept(shift, early) if tried else self._by_stars(reduced, frame, shift)

    def _said_blank(self, refused: Shift, frame: Projections) -> Shift:
        """``refused`` with its reason replaced where there was nothing to match
        (`judge.nothing_to_match`): an empty reference, no stars in either frame."""
        if refused.code is Reason.EMPTY:
            return refused
        verdict = nothing_to_match(
            _is_empty(self.projections), self.peaks.rows.size, BrightPeaks.of(frame).rows.size
        )
        if verdict is None:
            return refused
        return replace(refused, code=verdict[0], reason=verdict[1])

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
        return retried if choices.clear(retried, self.options) else refused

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
            if options.guide_point is not None:
                options = replace(options, guide_point=tuple(v - band for v in options.guide_point))
            self._inner = (band, ProjectionReference(image, options, excluded, edges=False))
        return self._inner

    def _projected(self, reduced: _Reduced, frame: Projections) -> Evidence:
        """The projections' answer: each axis correlated, checked in 2-D, refined."""
        found_x = reduced.x.correlate(frame.x, frame.noise_x)
        found_y = reduced.y.correlate(frame.y, frame.noise_y)
        start_x, start_y, similarity, fallback = choices.best_lags(
            reduced.projections, frame, found_x.candidates, found_y.candidates, self.options
        )
        first = (
            choices.first_guess(reduced.x.refine(found_x, start_x, frame.noise_x), start_x),
            choices.first_guess(reduced.y.refine(found_y, start_y, frame.noise_y), start_y),
        )
        along_x, along_y = refine_on_common_sky(reduced.projections, frame, first, self.options)
        along_x = replace(along_x, significance=found_x.significance)
        along_y = replace(along_y, significance=found_y.significance)
        return Evidence(along_x, along_y, similarity, fallback=fallback, empty=_is_empty(frame))

    def _match(self, reduced: _Reduced, frame: Projections) -> Shift:
        evidence = self._projected(reduced, frame)
        pixel = None
        if self._refines:
            pixel, evidence = self._on_pixels(reduced, frame, evidence)
        if pixel is not None and choices.pattern_may_pull(
            evidence, lambda: self._starlight_of(reduced), frame, self.options
        ):
            pixel = None  # the 2-D match, which takes the detector's pattern out, takes over
        if pixel is None:
            evidence = _on_strips(reduced.projections, frame, evidence, self.options)
        code, words, evidence = self._judged(reduced, frame, evidence, pixel)
        if pixel is None and not self._refines:
            pixel, code, words, evidence = self._pixels_if_needed(
                reduced, frame, evidence, (code, words)
            )
        return self._shift(evidence, code, words, pixel, frame.defects)

    def _pixels_if_needed(self, reduced: _Reduced, frame: Projections, evidence, verdict):
        """With ``refine="projections"``, the pixels where the projections cannot say
        enough (`choices.pixels_asked`): ``(pixel, code, words, evidence)``, pixel None
        where they are not used (`choices.pixels_taken`). Where the pixels' fit does not
        settle (the stars changed shape), or one star's projections lie off its mean
        motion on the pixels (`choices.shape_checked`), the answer is judged with the
        uncertainty that widened."""
        code, words = verdict
        asked = choices.pixels_asked(code, evidence)
        unchanged = (None, code, words, evidence)
        if not any(asked):
            return unchanged
        pixel, widened = self._on_pixels(reduced, frame, evidence)
        if pixel is None and (asked[1] or asked[2]) and widened.unsettled:  # changed shape
            return (None, *self._judged(reduced, frame, widened, None))
        if pixel is not None and asked[2]:  # one star: its shape checked, its answer kept
            checked = choices.shape_checked(pixel, evidence)
            if checked.sigmas() != evidence.sigmas():
                return (None, *self._judged(reduced, frame, checked, None))
        if pixel is None or not choices.pixels_taken(asked, pixel, None):
            return unchanged
        if asked[1] and choices.pattern_may_pull(
            evidence, lambda: self._starlight_of(reduced), frame, self.options
        ):
            return unchanged
        judged = self._judged(reduced, frame, evidence, pixel)
        if not choices.pixels_taken(asked, pixel, judged[0]):
            return unchanged
        return (pixel, *judged)

    def _shift(self, evidence: Evidence, code: Reason, words: str, pixel, defects: int) -> Shift:
        """The `Shift` the judged ``evidence`` says, at the guide point."""
        along_x, along_y = evidence.x, evidence.y
        turn = (0.0, 1.0) if pixel is None else (pixel.rotation, pixel.scale)
        x, y = self._at_guide_point(along_x.shift, along_y.shift, pixel)
        sigma_x, sigma_y = evidence.sigmas()
        return Shift(
            x=x,
            y=y,
            ok=code is Reason.TRUSTED,
            reason=words,
            sigma_x=sigma_x,
            sigma_y=sigma_y,
            significance_x=along_x.significance,
            significance_y=along_y.significance,
            flux_ratio=_flux_ratio(along_x, along_y),
            similarity=evidence.similarity,
            defects=defects,
            rotation=turn[0],
            scale=turn[1],
            code=code,
        )

    def _in_two_d(self, reduced: _Reduced, frame: Projections, refused: Shift) -> Shift:
        """Match again from a coarse 2-D correlation (`binned`), when the projections failed
        or were trusted only as imprecise; the answer kept is `choices.two_d_kept`'s."""
        ours = self._starlight_of(reduced)
        found = two_d_evidence(reduced.projections, frame, ours, self.options)
        if found is None:
            return refused
        evidence, pattern = found
        # the pixels' fit would take a detector pattern both frames share for starlight
        pixel = None
        if not pattern:
            pixel, evidence = self._on_pixels(reduced, frame, evidence)
        code, words, evidence = self._judged(reduced, frame, evidence, pixel)
        shift = self._shift(evidence, code, words, pixel, frame.defects)
        return choices.two_d_kept(refused, shift)

    def _by_stars(self, reduced: _Reduced, frame: Projections, before: Shift) -> Shift:
        """Match again from the motion the stars of both frames share (`starfield`), when
        the projections failed or were trusted only as imprecise (sparse faint fields);
        the answer kept is `choices.stars_kept`'s.
        """
        if reduced is not self._reduced:
            return before  # NaN pixels that differ from the reference's: the 2-D match
        if self._stars_found is None:
            ours = self._starlight_of(reduced)
            self._stars_found = find_stars(ours, reduced.projections.sky.noise)
        reach = self.options.max_shift or 0.5 * max(self.shape)
        cleaned = starlight(frame)
        found = find_stars(cleaned, frame.sky.noise)
        match = match_stars(self._stars_found, found, self.shape, reach)
        if match is None:
            return before
        sigma = choices.stars_sigma(match)
        along = [
            AxisMatch(value, sigma, match.significance, match.flux_ratio)
            for value in (match.x, match.y)
        ]
        agreement = similarity(reduced.projections, frame, match.x, match.y)
        # the stars' places, found on frames smoothed as a matched filter, are themselves
        # near the photon limit of faint frames, where the fit on the pixels does not settle
        evidence = Evidence(*along, agreement, matched=match.matched)
        turn = choices.turn_of(match, sigma)
        # a plain shift: refined on the pixels where their fit settles (`choices`)
        if choices.stars_on_pixels(turn, self._sparse_faint, self._starlight_of(reduced), cleaned):
            turn, _ = self._on_pixels(reduced, frame, evidence)
            turn = choices.pixels_over_stars(turn, sigma)
        code, words, evidence = self._judged(reduced, frame, evidence, turn)
        shift = self._shift(evidence, code, words, turn, frame.defects)
        return choices.stars_kept(before, shift)

    def _by_light(self, reduced: _Reduced, frame: Projections, refused: Shift) -> Shift:
        """Measure a lone star's light (`light`) where the fits refused as too uncertain.

        A star whose shape changed (a donut brighter on one side) moves as its light's
        centroid does; the fits that line up its edges then disagree and do not settle.
        The answer must lie within 2 px of the projections' (one star, not another),
        its uncertainty holds the shape change (`light.with_projections`), and it
        replaces the refusal only when trusted.
        """
        noise = (reduced.projections.sky.noise, frame.sky.noise)
        light = light_motion(self._starlight_of(reduced), starlight(frame), noise)
        if light is None:
            return refused
        evidence = self._projected(reduced, frame)
        along = with_projections(light, evidence.x, evidence.y)
        if along is None:
            return refused
        agreement = similarity(reduced.projections, frame, along[0].shift, along[1].shift)
        evidence = replace(evidence, x=along[0], y=along[1], similarity=agreement)
        code, words, evidence = self._judged(reduced, frame, evidence, None)
        shift = self._shift(evidence, code, words, None, frame.defects)
        return shift if shift.ok else refused

    def _starlight_of(self, reduced: _Reduced) -> np.ndarray:
        """The reference's `starlight` (the whole reference's made once)."""
        if reduced is not self._reduced:
            return starlight(reduced.projections)
        if self._starlight is None:
            self._starlight = starlight(reduced.projections)
        return self._starlight

    @property
    def _sparse_faint(self) -> bool:
        """Whether the reference is a sparse faint field (`choices.stars_first`)."""
        return choices.stars_first(self.peaks, self.projections.sky.noise)

    @property
    def _refines(self) -> bool:
        return self.options.refine == "pixels"

    def _judged(self, reduced: _Reduced, frame: Projections, evidence: Evidence, pixel):
        """The verdict on ``evidence`` with the pixels' motion (if any) in it, and that evidence.

        The stars are looked at only when all else holds.
        """
        evidence = replace(
            evidence,
            reference_stars=Stars(),
            frame_stars=Stars(),
            looked=False,
            area=float(frame.pixels.size),
        )
        if pixel is not None:
            evidence = replace(
                evidence,
                x=replace(evidence.x, shift=pixel.x, sigma=pixel.sigma_x),
                y=replace(evidence.y, shift=pixel.y, sigma=pixel.sigma_y),
                turned=pixel.turned,
                misfit=(0.0, 0.0),  # the projections' misfit is not the pixels'
            )
        code, words = judge(evidence, self.options)
        if code is Reason.TRUSTED:
            found = self._stars(reduced, frame, evidence, None if pixel is None else pixel.matrix)
            evidence = replace(evidence, **found)
            code, words = judge(evidence, self.options)
        return code, words, evidence

    def _at_guide_point(self, x: float, y: float, pixel: PixelMatch | None) -> tuple[float, float]:
        """The motion at the option's guide point, from that at the centre and the turn."""
        point = self.options.guide_point
        if point is None or pixel is None:
            return x, y
        offset = np.array(point, dtype=float) - frame_centre(self.shape)
        extra = pixel.matrix @ offset - offset
        return x + float(extra[0]), y + float(extra[1])

    def _on_pixels(
        self, reduced: _Reduced, frame: Projections, evidence: Evidence
    ) -> tuple[PixelMatch | None, Evidence]:
        """The projections' shift refined on the pixels near stars (or None), and ``evidence``.

        None when no tile of the reference carries starlight where the frame has it, or
        where the projections' answer stands (`choices.pixels_kept`).
        """
        if reduced is self._reduced:
            if self._pixels is None:
                self._pixels = PixelReference(reduced.projections)
            pixels = self._pixels
        else:  # NaN pixels that differ from the reference's: made for this frame
            pixels = PixelReference(reduced.projections)
        along_x, along_y = evidence.x, evidence.y
        match = pixels.refine(frame, (along_x.shift, along_y.shift))  # at the centre
        if match is None:
            return None, evidence
        return choices.pixels_kept(match, evidence)

    @property
    def peaks(self) -> BrightPeaks:
        """The reference's brightest star-like peaks, brightest first (found once)."""
        return self._peaks

    def _stars(self, reduced: _Reduced, frame: Projections, evidence: Evidence, matrix) -> dict:
        """Each frame's brightest stars looked for in the other (`stars_in_place`)."""
        found, known = stars_in_place(
            self.peaks,
            reduced.projections,
            frame,
            (evidence.x.shift, evidence.y.shift),
            _flux_ratio(evidence.x, evidence.y),
            matrix,
        )
        return {"reference_stars": found, "frame_stars": known, "looked": True}


def _on_strips(
    reference: Projections, frame: Projections, evidence: Evidence, options: MeasureOptions
) -> Evidence:
    """``evidence`` with the strips' answer (`strips.on_strips`) where `choices.strips_kept`
    takes it."""
    if not (np.isfinite(evidence.x.shift) and np.isfinite(evidence.y.shift)):
        return evidence
    shift = (evidence.x.shift, evidence.y.shift)
    return choices.strips_kept(evidence, on_strips(reference, frame, shift, options.lowpass))


def _flux_ratio(along_x: AxisMatch, along_y: AxisMatch) -> float:
    """Frame starlight over the reference's, from both axes' correlation amplitudes."""
    return 0.5 * (along_x.amplitude + along_y.amplitude)


def _is_empty(frame: Projections) -> bool:
    """Whether the frame has no variation at all (its projections are flat)."""
    return all(np.ptp(v) <= 1e-9 * (np.abs(v).max() + 1.0) for v in (frame.x, frame.y))
