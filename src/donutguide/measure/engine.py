"""The measurement on arrays: a reference's projections, matched to a frame's.

1. Both frames are reduced to clean projections (`projections`).
2. Each axis is correlated over the whole frame; the best few whole-pixel
   lags are kept (`correlate`).
3. A coarse 2-D check picks the pair of lags whose strips agree (`verify`).
4. Each axis is refined to sub-pixel on the sky both frames cover (`overlap`).
5. The evidence is judged in one place (`judge`): significance, uncertainty, 2-D
   agreement, and whether each frame's brightest stars are where the motion puts
   them in the other (`stars`).
6. A frame the projections refuse, or measure only roughly (sparse faint fields,
   turned fields), is matched by its stars (`starfield`): the turn and shift most
   pairs of stars share, any turn, a similarity fitted to the stars matched.
7. Failing that, a coarse 2-D correlation of the cleaned frames (`two_d`).
8. A frame refused for not lining up is measured once more without a band at its
   edges, where stars come in and go out; that answer must line up clearly.
9. A frame refused as too uncertain that holds one star alone (a defocused donut
   that changed shape, where the fits do not settle) is measured by its light's
   centroid (`light`), with the shape change in its uncertainty.
10. A refusal with nothing to match says so: an empty reference, a frame or a
    reference with no stars (`judge.nothing_to_match`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from donutguide.errors import InputError
from donutguide.measure.correlate import AxisMatch, AxisReference
from donutguide.measure.fixed import detector_spike
from donutguide.measure.judge import Evidence, clear, judge, nothing_to_match
from donutguide.measure.light import light_motion, with_projections
from donutguide.measure.options import MeasureOptions
from donutguide.measure.overlap import refine_on_common_sky
from donutguide.measure.pixels import PixelMatch, PixelReference
from donutguide.measure.projections import Projections, project
from donutguide.measure.scatter import on_strips
from donutguide.measure.shift import Reason, Shift, frame_centre
from donutguide.measure.starfield import StarList, StarMatch, find_stars, match_stars
from donutguide.measure.stars import BrightPeaks, Stars, stars_in_place
from donutguide.measure.tiles import clean_frame
from donutguide.measure.two_d import FAINT, pattern_may_pull, two_d_evidence
from donutguide.measure.verify import similarity

__all__ = ["MIN_SIZE", "ProjectionReference"]

MIN_SIZE = 4
_INNER_LEAST = 32  # px: a frame less its edge band must keep at least this much
# refusals that a turn or a change of scale, unseen by the projections, may explain
_A_TURN_MAY_EXPLAIN = (Reason.NOT_ALIGNED, Reason.STARS_MISSING, Reason.STARS_UNKNOWN)
_PIXELS_AGREE = 2.0  # px: the pixels' answer is kept when within this of the projections'
_CONFIRMED = 4.0  # and, resting on few tiles, within this many sigmas of it
_STAR_PLACE = 0.1  # px: the least scatter of a found star's place taken (one frame's peaks)
_TURN_SIGMAS = 4.0  # a turn or change of scale of the stars is kept from this many sigmas
# the strips' answer replaces the projections' lying off it by more than this many of its
# sigmas and this many px (noise-free, the strips of broad donuts err by 0.005 px)
_MISFIT_SIGMAS = 2.0
_MISFIT_ACTED = 0.02
# and resting on this many strips in effect: one star over two or three strips (a donut
# that changed shape) is weighed otherwise by them, no better (a crowded field: 14)
_MISFIT_STRIPS = 8.0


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
        self._clean: np.ndarray | None = None  # cleaned pixels, made at the first 2-D match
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
        shift = self._match(reduced, frame)
        if shift.code is not Reason.EMPTY and (not shift.ok or _imprecise(shift)):
            shift = self._by_stars(reduced, frame, shift)
        if shift.code is not Reason.EMPTY and (not shift.ok or _imprecise(shift)):
            shift = self._in_two_d(reduced, frame, shift)
        if not shift.ok and self._edges and _edges_may_explain(shift):
            shift = self._without_edges(image, shift)
        if shift.code is Reason.UNCERTAIN:
            shift = self._by_light(reduced, frame, shift)
        return shift if shift.ok else self._said_blank(shift, frame)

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
        return retried if clear(retried, self.options) else refused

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
        start_x, start_y, similarity, fallback = self._choose(
            reduced.projections, frame, found_x.candidates, found_y.candidates
        )
        first = (
            _first_guess(reduced.x, found_x, start_x, frame.noise_x),
            _first_guess(reduced.y, found_y, start_y, frame.noise_y),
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
        if pixel is not None and pattern_may_pull(
            evidence, lambda: self._clean_of(reduced), frame, self.options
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
        enough: ``(pixel, code, words, evidence)``, pixel None where they are not used.

        A refusal that a turn may explain, which the projections cannot see, is judged
        against the turn the pixels measure. An answer too imprecise to stand alone
        (faint stars, broad donuts: `two_d.FAINT`), trusted or refused for it, takes
        the pixels' answer when that is trusted, as the default does; else the 2-D
        match that follows may do better. Where the pixels' fit does not settle (the
        stars changed shape), the answer is judged with the uncertainty it widened.
        """
        code, words = verdict
        turn = code in _A_TURN_MAY_EXPLAIN
        imprecise = (
            code in (Reason.TRUSTED, Reason.UNCERTAIN) and not max(evidence.sigmas()) <= FAINT
        )
        unchanged = (None, code, words, evidence)
        if not (turn or imprecise):
            return unchanged
        pixel, widened = self._on_pixels(reduced, frame, evidence)
        if pixel is None and imprecise and widened.unsettled:  # the stars changed shape
            return (None, *self._judged(reduced, frame, widened, None))
        if pixel is None or (turn and not pixel.turned):
            return unchanged
        if imprecise and pattern_may_pull(
            evidence, lambda: self._clean_of(reduced), frame, self.options
        ):
            return unchanged
        judged = self._judged(reduced, frame, evidence, pixel)
        if imprecise and judged[0] is not Reason.TRUSTED:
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
        """Match again from a coarse 2-D correlation (`coarse`), when the projections failed
        or were trusted only as imprecise.

        The answer replaces a refusal when trusted; when the projections found no
        clear peak (the 2-D numbers are then the nearer the truth); and when they
        found one too imprecise to trust and the 2-D match a clear one. It replaces
        an imprecise trusted answer when trusted and more precise.
        """
        found = two_d_evidence(reduced.projections, frame, self._clean_of(reduced), self.options)
        if found is None:
            return refused
        evidence, pattern = found
        # the pixels' fit would take a detector pattern both frames share for starlight
        pixel = None
        if not pattern:
            pixel, evidence = self._on_pixels(reduced, frame, evidence)
        code, words, evidence = self._judged(reduced, frame, evidence, pixel)
        shift = self._shift(evidence, code, words, pixel, frame.defects)
        if refused.ok:
            return shift if shift.ok and _worst_sigma(shift) < _worst_sigma(refused) else refused
        if shift.ok or refused.code is Reason.NO_PEAK:
            return shift
        clear = shift.code not in (Reason.NO_PEAK, Reason.AMBIGUOUS)
        return shift if refused.code is Reason.UNCERTAIN and clear else refused

    def _by_stars(self, reduced: _Reduced, frame: Projections, before: Shift) -> Shift:
        """Match again from the motion the stars of both frames share (`starfield`), when
        the projections failed or were trusted only as imprecise (sparse faint fields).

        The answer replaces ``before`` when trusted and either ``before`` was refused or
        is less precise.
        """
        if reduced is not self._reduced:
            return before  # NaN pixels that differ from the reference's: the 2-D match
        if self._stars_found is None:
            self._stars_found = find_stars(self._clean_of(reduced), reduced.projections.sky.noise)
        reach = self.options.max_shift or 0.5 * max(self.shape)
        cleaned = clean_frame(frame)
        found = find_stars(cleaned, frame.sky.noise)
        match = match_stars(self._stars_found, found, self.shape, reach)
        if match is None:
            return before
        sigma = max(match.spread, _STAR_PLACE) / math.sqrt(match.matched)
        along = [
            AxisMatch(value, sigma, match.significance, match.flux_ratio)
            for value in (match.x, match.y)
        ]
        agreement = similarity(reduced.projections, frame, match.x, match.y)
        # the stars' places, found on frames smoothed as a matched filter, are themselves
        # near the photon limit of faint frames, where the fit on the pixels does not settle
        evidence = Evidence(*along, agreement, matched=match.matched)
        turn = _turn_of(match, sigma)
        # a plain shift: refined on the pixels where their fit settles, unless a detector
        # pattern both frames share would pull that fit toward no motion (`fixed`)
        # and kept only where more precise than the stars' (faint stars: it is not)
        if turn is None and not detector_spike(self._clean_of(reduced), cleaned) > 0:
            turn, _ = self._on_pixels(reduced, frame, evidence)
            if turn is not None and not max(turn.sigma_x, turn.sigma_y) < sigma:
                turn = None
        code, words, evidence = self._judged(reduced, frame, evidence, turn)
        shift = self._shift(evidence, code, words, turn, frame.defects)
        better = not before.ok or _worst_sigma(shift) < _worst_sigma(before)
        return shift if shift.ok and better else before

    def _by_light(self, reduced: _Reduced, frame: Projections, refused: Shift) -> Shift:
        """Measure a lone star's light (`light`) where the fits refused as too uncertain.

        A star whose shape changed (a donut brighter on one side) moves as its light's
        centroid does; the fits that line up its edges then disagree and do not settle.
        The answer must lie within 2 px of the projections' (one star, not another),
        its uncertainty holds the shape change (`light.with_projections`), and it
        replaces the refusal only when trusted.
        """
        noise = (reduced.projections.sky.noise, frame.sky.noise)
        light = light_motion(self._clean_of(reduced), clean_frame(frame), noise)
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

    def _clean_of(self, reduced: _Reduced) -> np.ndarray:
        """The reference's pixels cleaned (`clean_frame`; the whole reference's made once)."""
        if reduced is not self._reduced:
            return clean_frame(reduced.projections)
        if self._clean is None:
            self._clean = clean_frame(reduced.projections)
        return self._clean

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
        when the fit does not converge within 2 px of the projections' answer (compared
        on the tiles' mean motion, which is what the projections see), or, resting on
        too few tiles to vouch for itself, not within 4 sigmas of it: the projections'
        answer stands. A fit that does not settle says the frame's stars are not the
        reference's moved (a donut that changed shape): the projections' answer is
        then known no better than where the fit's mean motion went, and its
        uncertainty in ``evidence`` is widened to that.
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
        plain_x, plain_y = match.plain  # the mean motion, as the projections see it
        apart = (abs(plain_x - along_x.shift), abs(plain_y - along_y.shift))
        if not match.converged:
            return None, replace(
                evidence,
                x=replace(along_x, sigma=float(np.fmax(along_x.sigma, apart[0]))),
                y=replace(along_y, sigma=float(np.fmax(along_y.sigma, apart[1]))),
                unsettled=True,
            )
        if not match.vouched:  # too few tiles to vouch for it: the projections must agree
            sigmas = (
                np.hypot(match.sigma_x, along_x.sigma),
                np.hypot(match.sigma_y, along_y.sigma),
            )
            if any(d > _CONFIRMED * s for d, s in zip(apart, sigmas, strict=True)):
                return None, evidence
        return (match if max(apart) <= _PIXELS_AGREE else None), evidence

    def _choose(self, reference: Projections, frame: Projections, xs, ys):
        """The pair of candidate lags whose 2-D check agrees best, and whether it was a fallback.

        The highest peaks are tried first; the others only when those fail the
        check, so the common case costs one check. The judge asks more of a pair
        found that way (`MeasureOptions.clear_similarity`).
        """
        best = (int(xs[0]), int(ys[0]))
        best_similarity = similarity(reference, frame, *best)
        if not best_similarity < self.options.min_similarity:
            return (*best, best_similarity, False)
        for x in xs:
            for y in ys:
                agreement = similarity(reference, frame, float(x), float(y))
                if agreement > best_similarity:
                    best, best_similarity = (int(x), int(y)), agreement
        return (*best, best_similarity, True)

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


def _edges_may_explain(shift: Shift) -> bool:
    """Whether a refusal could come from what crossed the frame's edges.

    The stars not lining up in 2-D, a wrong match, or a shift that is not a
    number: yes. Too little starlight or no peak at all (cloud, an empty frame):
    no, a smaller frame would only hold less.
    """
    return shift.code in (Reason.NOT_ALIGNED, Reason.WRONG_MATCH, Reason.NOT_FINITE) or not (
        math.isfinite(shift.x) and math.isfinite(shift.y)
    )


def _on_strips(
    reference: Projections, frame: Projections, evidence: Evidence, options: MeasureOptions
) -> Evidence:
    """``evidence`` with the strips' answer (`scatter.on_strips`) along each axis where
    it is the more precise, or where the projections lie clearly off it (in a crowded
    field their noise alone says 0.005 px where they err by 0.1 px, and the strips'
    0.01 px holds); elsewhere with the projections' misfit beside it.

    Projections too imprecise to trust alone (faint stars, broad donuts: `two_d.FAINT`)
    keep their answer: the 2-D match that follows does better than the strips there.
    """
    matches, misfits = [evidence.x, evidence.y], [0.0, 0.0]
    if not all(np.isfinite(m.shift) for m in matches):
        return evidence
    answers = on_strips(reference, frame, (matches[0].shift, matches[1].shift), options.lowpass)
    for axis, (match, answer) in enumerate(zip(matches, answers, strict=True)):
        if answer is None:
            continue
        misfit = answer.misfit(match.shift)
        apart = misfit > max(_MISFIT_ACTED, _MISFIT_SIGMAS * answer.sigma)
        apart = apart and answer.strips >= _MISFIT_STRIPS
        if (answer.sigma < match.sigma or apart) and match.sigma <= FAINT:
            matches[axis] = replace(match, shift=answer.shift, sigma=answer.sigma)
        else:
            misfits[axis] = misfit
    return replace(evidence, x=matches[0], y=matches[1], misfit=(misfits[0], misfits[1]))


def _turn_of(match: StarMatch, sigma: float) -> PixelMatch | None:
    """The stars' turn and change of scale as a turned match, or None where neither
    stands `_TURN_SIGMAS` of its uncertainty out (the plain shift is then the answer)."""
    turn = math.radians(match.rotation)
    spread = _TURN_SIGMAS * max(match.turn_sigma, 1e-12)
    if abs(turn) <= spread and abs(match.scale - 1.0) <= spread:
        return None
    return PixelMatch(
        match.x,
        match.y,
        sigma,
        sigma,
        match.rotation,
        match.scale,
        match.matrix,
        match.flux_ratio,
        match.matched,
        converged=True,
    )


def _worst_sigma(shift: Shift) -> float:
    return max(shift.sigma_x, shift.sigma_y)


def _imprecise(shift: Shift) -> bool:
    """Whether a trusted answer is so uncertain that a 2-D match may do better (faint frames)."""
    return shift.ok and not _worst_sigma(shift) <= FAINT


def _flux_ratio(along_x: AxisMatch, along_y: AxisMatch) -> float:
    """Frame starlight over the reference's, from both axes' correlation amplitudes."""
    return 0.5 * (along_x.amplitude + along_y.amplitude)


def _is_empty(frame: Projections) -> bool:
    """Whether the frame has no variation at all (its projections are flat)."""
    return all(np.ptp(v) <= 1e-9 * (np.abs(v).max() + 1.0) for v in (frame.x, frame.y))


def _first_guess(axis: AxisReference, found, start: int, noise: float) -> float:
    """The sub-pixel peak of the whole-frame correlation, or ``start`` if it fails."""
    guess = axis.refine(found, start, noise).shift
    return guess if np.isfinite(guess) and abs(guess - start) <= 1.0 else float(start)
