"""The one place where the engine chooses between competing answers, and why.

The verdict on one answer (`verdict.judge`: trusted, or refused and why) is the
judge's; when two ways of measuring both answer, the rules here say which stands.
In the order a frame meets them:

- the candidate lags of the projections: the highest peaks, or the pair whose
  strips line up best (`best_lags`), and the sub-pixel peak or the whole lag
  (`first_guess`);
- the strips' answer or the projections' (`strips_kept`: the more precise, unless
  the projections find the frame faint);
- the pixels' answer or the projections' (`pixels_kept`: within `PIXELS_AGREE` px
  of it, and within `CONFIRMED` sigmas when few tiles vouch for it; a fit that did
  not settle widens the projections' uncertainty), and not at all where a
  detector pattern both frames share may have pulled it (`pattern_may_pull`);
  with ``refine="projections"``, when the pixels are asked (`pixels_asked`) and
  kept (`pixels_taken`);
- whether to look further, by stars and in 2-D (`look_further`: a refusal, or an
  answer less precise than `FAINT`), and whether the match by stars comes first
  (`stars_first`: a sparse faint field, fewer than `SPARSE` bright peaks, the
  brightest under `DIM` sigmas);
- the match by stars: its uncertainty (`stars_sigma`, each star placed no better
  than `STAR_PLACE`), its turn (`turn_of`, from `TURN_SIGMAS`), the pixels'
  refinement of its plain shift (`stars_on_pixels`, `pixels_over_stars`), and its
  answer against the one before it (`stars_kept`);
- the 2-D match against the answer before it (`two_d_kept`), and its axes against
  the projections' refinement of them (`two_d_axes`, within `NEAR` px);
- the answer without the frame's edges against the refusal (`edges_may_explain`,
  `clear`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from donutguide.measure.clean.detector import detector_spike
from donutguide.measure.clean.projections import Projections
from donutguide.measure.clean.starlight import starlight
from donutguide.measure.coarse.correlate import AxisMatch
from donutguide.measure.coarse.starfield import StarMatch
from donutguide.measure.judge.agreement import similarity
from donutguide.measure.judge.stars import BrightPeaks
from donutguide.measure.judge.verdict import Evidence, judge
from donutguide.measure.options import MeasureOptions
from donutguide.measure.refine.pixels import PixelMatch
from donutguide.measure.shift import Reason, Shift

if TYPE_CHECKING:
    from donutguide.measure.coarse.binned import CoarseMatch

__all__ = [
    "CONFIRMED",
    "DIM",
    "FAINT",
    "NEAR",
    "PIXELS_AGREE",
    "SPARSE",
    "STAR_PLACE",
    "TURN_SIGMAS",
    "best_lags",
    "clear",
    "edges_may_explain",
    "faint",
    "first_guess",
    "look_further",
    "pattern_may_pull",
    "pixels_asked",
    "pixels_kept",
    "pixels_over_stars",
    "pixels_taken",
    "shape_checked",
    "stars_first",
    "stars_kept",
    "stars_on_pixels",
    "stars_sigma",
    "strips_kept",
    "turn_of",
    "two_d_axes",
    "two_d_kept",
    "worst_sigma",
]

FAINT = 0.15  # px: projections no more precise than this find a frame faint (see `faint`)
PIXELS_AGREE = 2.0  # px: the pixels' answer is kept when within this of the projections'
CONFIRMED = 4.0  # and, resting on few tiles, within this many sigmas of it
STAR_PLACE = 0.1  # px: the least scatter of a found star's place taken (one frame's peaks)
TURN_SIGMAS = 4.0  # a turn or change of scale of the stars is kept from this many sigmas
NEAR = 1.0  # px: the projections' refinement of a 2-D match is kept only this near it
# the strips' answer replaces the projections' lying off it by more than this many of its
# sigmas and this many px (noise-free, the strips of broad donuts err by 0.005 px)
MISFIT_SIGMAS = 2.0
MISFIT_ACTED = 0.02
# and resting on this many strips in effect: one star over two or three strips (a donut
# that changed shape) is weighed otherwise by them, no better (a crowded field: 14)
MISFIT_STRIPS = 8.0
LONE_STRIPS = 2.0  # strips' light on fewer strips than this (in effect) is one star's
LONE_SIGMAS = 3.0  # its projections' answer this far from the pixels' mean motion: widened
SPARSE = 32  # a reference with fewer bright star-like peaks than this is a sparse field
DIM = 100.0  # and faint when its brightest peak's box holds less than this many sigmas
_FEWEST_PEAKS = 5  # a match by stars needs this many stars at least
# refusals that a turn or a change of scale, unseen by the projections, may explain
_A_TURN_MAY_EXPLAIN = (Reason.NOT_ALIGNED, Reason.STARS_MISSING, Reason.STARS_UNKNOWN)


def worst_sigma(shift: Shift) -> float:
    """The larger of a shift's two uncertainties."""
    return max(shift.sigma_x, shift.sigma_y)


def _imprecise(shift: Shift) -> bool:
    """Whether a trusted answer is so uncertain that a 2-D match may do better (faint frames)."""
    return shift.ok and not worst_sigma(shift) <= FAINT


def look_further(shift: Shift) -> bool:
    """Whether to match again (by stars, then in 2-D): refused, or trusted but imprecise,
    and not an empty frame."""
    return shift.code is not Reason.EMPTY and (not shift.ok or _imprecise(shift))


def stars_first(peaks: BrightPeaks, noise: float) -> bool:
    """Whether the match by stars is tried before the projections: a sparse faint field.

    Its projections hold little more than noise; they and the pixels' fit from their
    start cost a frame's measurement and fail, where the match by stars answers. The
    reference's bright peaks (``peaks``, found once; ``noise``: a pixel's) tell such a
    field: fewer than `SPARSE`, the brightest under `DIM` sigmas of its box's noise,
    and enough for a match by stars. When the stars give no trusted answer precise
    enough (`look_further`), the projections follow, and that answer is weighed
    against theirs as when it comes after them (`stars_kept`).
    """
    count = peaks.rows.size
    return _FEWEST_PEAKS <= count < SPARSE and peaks.brightest(noise) < DIM


def first_guess(refined: AxisMatch, start: int) -> float:
    """The sub-pixel peak of the whole-frame correlation (``refined`` from the whole lag
    ``start``), or ``start`` where it fails or strays more than a pixel."""
    guess = refined.shift
    return guess if np.isfinite(guess) and abs(guess - start) <= 1.0 else float(start)


def best_lags(reference: Projections, frame: Projections, xs, ys, options: MeasureOptions):
    """The pair of candidate lags whose 2-D check agrees best, and whether it was a fallback.

    The highest peaks are tried first; the others only when those fail the
    check, so the common case costs one check. The judge asks more of a pair
    found that way (`MeasureOptions.clear_similarity`).
    """
    best = (int(xs[0]), int(ys[0]))
    best_similarity = similarity(reference, frame, *best)
    if not best_similarity < options.min_similarity:
        return (*best, best_similarity, False)
    for x in xs:
        for y in ys:
            agreement = similarity(reference, frame, float(x), float(y))
            if agreement > best_similarity:
                best, best_similarity = (int(x), int(y)), agreement
    return (*best, best_similarity, True)


def strips_kept(evidence: Evidence, answers) -> Evidence:
    """``evidence`` with the strips' ``answers`` (`strips.on_strips`) along each axis where
    they are the more precise, or where the projections lie clearly off them (in a
    crowded field their noise alone says 0.005 px where they err by 0.1 px, and the
    strips' 0.01 px holds: `MISFIT_SIGMAS`, `MISFIT_ACTED`, `MISFIT_STRIPS`); elsewhere
    with the projections' misfit beside it.

    Projections too imprecise to trust alone (faint stars, broad donuts: `FAINT`)
    keep their answer: the 2-D match that follows does better than the strips there.
    """
    matches, misfits = [evidence.x, evidence.y], [0.0, 0.0]
    lone = any(answer is not None and answer.strips < LONE_STRIPS for answer in answers)
    for axis, (match, answer) in enumerate(zip(matches, answers, strict=True)):
        if answer is None:
            continue
        misfit = answer.misfit(match.shift)
        apart = misfit > max(MISFIT_ACTED, MISFIT_SIGMAS * answer.sigma)
        apart = apart and answer.strips >= MISFIT_STRIPS
        if (answer.sigma < match.sigma or apart) and match.sigma <= FAINT:
            matches[axis] = replace(match, shift=answer.shift, sigma=answer.sigma)
        else:
            misfits[axis] = misfit
    return replace(evidence, x=matches[0], y=matches[1], misfit=(misfits[0], misfits[1]), lone=lone)


def pixels_kept(match: PixelMatch, evidence: Evidence) -> tuple[PixelMatch | None, Evidence]:
    """The pixels' ``match`` where it stands beside the projections' ``evidence`` (or None),
    and that evidence.

    None when the fit does not converge within `PIXELS_AGREE` px of the projections'
    answer (compared on the tiles' mean motion, which is what the projections see),
    or, resting on too few tiles to vouch for itself, not within `CONFIRMED` sigmas
    of it: the projections' answer stands. A fit that does not settle says the
    frame's stars are not the reference's moved (a donut that changed shape): the
    projections' answer is then known no better than where the fit's mean motion
    went, and its uncertainty in ``evidence`` is widened to that.
    """
    along_x, along_y = evidence.x, evidence.y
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
        if any(d > CONFIRMED * s for d, s in zip(apart, sigmas, strict=True)):
            return None, evidence
    return (match if max(apart) <= PIXELS_AGREE else None), evidence


def faint(evidence: Evidence, options: MeasureOptions) -> bool:
    """Whether the projections find no clear peak, or one no more precise than `FAINT`."""
    strict = replace(options, max_sigma=min(options.max_sigma, FAINT))
    return judge(evidence, strict)[0] in (Reason.UNCERTAIN, Reason.NO_PEAK)


def pattern_may_pull(
    evidence: Evidence,
    clean: Callable[[], np.ndarray],
    frame: Projections,
    options: MeasureOptions,
) -> bool:
    """Whether a detector pattern both frames share may have pulled the pixels' fit.

    Asked only of a frame the projections alone (``evidence``) find faint (`faint`):
    the pixels' fit then rests on little starlight, and a pattern fixed at the
    same pixels of both frames (`detector`) pulls it toward no motion; the 2-D match,
    which takes the detector's pattern out, takes over. ``clean`` gives the
    reference's pixels cleaned, called only for such a frame (it cleans the whole
    frame, which the other frames need not pay for).
    """
    if not faint(evidence, options):
        return False
    return detector_spike(clean(), starlight(frame)) > 0


def pixels_asked(code: Reason, evidence: Evidence) -> tuple[bool, bool, bool]:
    """With ``refine="projections"``, whether the pixels are asked: ``(turn, imprecise,
    lone)``.

    A refusal that a turn may explain, which the projections cannot see, is judged
    against the turn the pixels measure (``turn``). An answer too imprecise to stand
    alone (faint stars, broad donuts: `FAINT`), trusted or refused for it, takes the
    pixels' answer when that is trusted, as the default does (``imprecise``); else
    the 2-D match that follows may do better. A trusted answer that rests on one star
    (`Evidence.lone`) is only checked (``lone``): a fit on the pixels that does not
    settle says the star changed shape, which the projections' uncertainty does not
    hold (a donut brighter on one side moves their peak by a tenth of a pixel).
    """
    turn = code in _A_TURN_MAY_EXPLAIN
    imprecise = code in (Reason.TRUSTED, Reason.UNCERTAIN) and not max(evidence.sigmas()) <= FAINT
    lone = code is Reason.TRUSTED and evidence.lone and not imprecise
    return turn, imprecise, lone


def shape_checked(match: PixelMatch, evidence: Evidence) -> Evidence:
    """``evidence`` of one star (`Evidence.lone`) with each axis's uncertainty widened to
    the pixels' mean motion (``match.plain``, what the projections see of the star)
    where that lies more than `LONE_SIGMAS` of it away.

    The projections of one star know its place to a thousandth of a pixel if its
    shape holds; a donut brighter on one side moves their peak by a tenth, and only
    the pixels, which see the star in 2-D, show it.
    """
    axes = []
    for along, plain in zip((evidence.x, evidence.y), match.plain, strict=True):
        apart = abs(plain - along.shift)
        if apart > LONE_SIGMAS * along.sigma:  # False for NaN
            along = replace(along, sigma=float(apart))
        axes.append(along)
    return replace(evidence, x=axes[0], y=axes[1])


def pixels_taken(asked: tuple[bool, bool, bool], pixel: PixelMatch, code: Reason | None) -> bool:
    """Whether the pixels' answer asked for (`pixels_asked`) replaces the projections'
    (never where it was asked only as a check).

    ``code`` is the verdict on the pixels' answer (None: not judged yet, when the
    answer is first looked at).
    """
    turn, imprecise, _ = asked
    if (turn and not pixel.turned) or not (turn or imprecise):
        return False
    return code is None or not imprecise or code is Reason.TRUSTED


def stars_sigma(match: StarMatch) -> float:
    """The uncertainty of the stars' motion: their scatter about it, each star placed no
    better than `STAR_PLACE`, over the root of the stars matched."""
    return max(match.spread, STAR_PLACE) / math.sqrt(match.matched)


def turn_of(match: StarMatch, sigma: float) -> PixelMatch | None:
    """The stars' turn and change of scale as a turned match, or None where neither
    stands `TURN_SIGMAS` of its uncertainty out (the plain shift is then the answer)."""
    turn = math.radians(match.rotation)
    spread = TURN_SIGMAS * max(match.turn_sigma, 1e-12)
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


def stars_on_pixels(
    turn: PixelMatch | None, sparse_faint: bool, ours: np.ndarray, theirs: np.ndarray
) -> bool:
    """Whether the stars' plain shift (``turn`` None: they did not turn) is refined on the
    pixels: not in a sparse faint field (``sparse_faint``, `stars_first`), where that fit
    is less precise than the stars (`pixels_over_stars` drops it: 0.05-0.12 px against
    the stars' 0.024-0.035 on ten frames of 20 stars of SNR 10-30), and not where a
    detector pattern both frames' starlight (``ours``, ``theirs``) share would pull that
    fit toward no motion (`clean.detector`)."""
    return turn is None and not sparse_faint and not detector_spike(ours, theirs) > 0


def pixels_over_stars(pixel: PixelMatch | None, sigma: float) -> PixelMatch | None:
    """The pixels' refinement of the stars' plain shift, kept only where more precise than
    the stars' own ``sigma`` (faint stars: it is not)."""
    if pixel is not None and not max(pixel.sigma_x, pixel.sigma_y) < sigma:
        return None
    return pixel


def stars_kept(before: Shift, shift: Shift) -> Shift:
    """The stars' answer ``shift`` when trusted and ``before`` was refused or is less
    precise; else ``before``."""
    better = not before.ok or worst_sigma(shift) < worst_sigma(before)
    return shift if shift.ok and better else before


def two_d_kept(refused: Shift, shift: Shift) -> Shift:
    """The 2-D match's answer ``shift`` or the one before it (``refused``).

    The answer replaces a refusal when trusted; when the projections found no
    clear peak (the 2-D numbers are then the nearer the truth); and when they
    found one too imprecise to trust and the 2-D match a clear one. It replaces
    an imprecise trusted answer when trusted and more precise.
    """
    if refused.ok:
        return shift if shift.ok and worst_sigma(shift) < worst_sigma(refused) else refused
    if shift.ok or refused.code is Reason.NO_PEAK:
        return shift
    distinct = shift.code not in (Reason.NO_PEAK, Reason.AMBIGUOUS)
    return shift if refused.code is Reason.UNCERTAIN and distinct else refused


def two_d_axes(
    coarse: CoarseMatch, along_x: AxisMatch, along_y: AxisMatch
) -> tuple[AxisMatch, AxisMatch]:
    """The axes to judge, from a 2-D match and the projections' refinement of it (``along_*``).

    The projections of a faint frame wander from a good start: a match that
    knows its uncertainty (refined on the unbinned pixels) is the better answer;
    one that does not is refined on the projections if they stay within `NEAR`
    px of it (else it stands, with no uncertainty to trust it by). The
    significance is the 2-D match's, and so is the flux ratio when measured.
    """
    near = max(abs(along_x.shift - coarse.x), abs(along_y.shift - coarse.y)) <= NEAR
    known = math.isfinite(coarse.sigma_x + coarse.sigma_y)
    axes = []
    for along, shift, sigma in (
        (along_x, coarse.x, coarse.sigma_x),
        (along_y, coarse.y, coarse.sigma_y),
    ):
        if known or not near:
            along = replace(along, shift=shift, sigma=sigma)
        if math.isfinite(coarse.flux_ratio):
            along = replace(along, amplitude=coarse.flux_ratio)
        axes.append(replace(along, significance=coarse.significance))
    return axes[0], axes[1]


def edges_may_explain(shift: Shift) -> bool:
    """Whether a refusal could come from what crossed the frame's edges.

    The stars not lining up in 2-D, a wrong match, or a shift that is not a
    number: yes. Too little starlight or no peak at all (cloud, an empty frame):
    no, a smaller frame would only hold less.
    """
    return shift.code in (Reason.NOT_ALIGNED, Reason.WRONG_MATCH, Reason.NOT_FINITE) or not (
        math.isfinite(shift.x) and math.isfinite(shift.y)
    )


def clear(shift: Shift, options: MeasureOptions) -> bool:
    """Whether a second answer (found without the frame's edges) may replace a refusal.

    It must be trusted, line up clearly in 2-D, and hold no more than the largest
    trusted excess of the reference's starlight: with the edges gone, a frame
    should hold no more light than the reference (clouds: less).
    """
    lines_up = shift.similarity >= options.clear_similarity or shift.rotation or shift.scale != 1
    return shift.ok and bool(lines_up) and shift.flux_ratio <= options.max_brighter
