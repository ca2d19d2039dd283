"""The one place where a measurement is trusted or refused, and why in words.

(Which of two answers stands, when two ways of measuring both answer, is said in
`choices`.)

The engine gathers the evidence (`Evidence`): each axis's correlation peak, the
strips' 2-D agreement, whether the pixels measured a turn, and whether the stars
of each frame are where the fitted motion puts them in the other. `judge` weighs
it against the named thresholds of `MeasureOptions` and returns a `Reason` code
with its words; nothing downstream reads the words to decide.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from donutguide.measure.coarse.correlate import AxisMatch
from donutguide.measure.judge.stars import Stars
from donutguide.measure.options import MeasureOptions
from donutguide.measure.shift import Reason

__all__ = ["Evidence", "judge", "nothing_to_match", "shown_against"]

_ANOTHER = "another field?"
# a match that at most one star vouches for is trusted only for a move so small that a
# star of another field falls that near by chance this rarely
_CHANCE = 0.01


@dataclass(frozen=True)
class Evidence:
    """What a measurement rests on.

    Attributes
    ----------
    x, y : AxisMatch
        Each axis's refined correlation peak.
    similarity : float
        The strips' 2-D agreement at the shift (see `Shift.similarity`).
    fallback : bool
        The lags were found only after the highest peaks failed the 2-D check.
    empty : bool
        The frame has no variation at all.
    turned : bool
        The pixels measured a turn or a change of scale: the strips, which see a
        plain shift, cannot judge it; the stars do, against the fitted motion.
    distinct : float
        The 2-D correlation peak's height over the next highest (inf: no 2-D match made).
    unsettled : bool
        The pixels' fit did not settle (the stars changed shape): the axes'
        uncertainties were widened to where it went.
    reference_stars : Stars
        The reference's brightest stars found in the frame.
    frame_stars : Stars
        The frame's brightest stars found in the reference (asked when the
        reference's alone are too few to settle it).
    misfit : (float, float)
        How far each axis's shift lies from the strips' answer beyond that answer's
        own uncertainty (see `donutguide.measure.refine.strips`): part of its uncertainty.
        Judged last, so that a frame of another field is refused as such.
    lone : bool
        The strips' light lies, along an axis, in so few strips that it is in effect
        one star's: their scatter cannot show that star's shape changed.
    matched : int
        Stars matched one to one between the frames at the motion (`starfield`; 0: no
        such match made): they line up in 2-D, whatever the strips say.
    looked : bool
        The stars were looked for (``reference_stars`` and ``frame_stars`` say what was found).
    area : float
        The frame's pixels (how far a match few stars vouch for may be trusted to move).
    """

    x: AxisMatch
    y: AxisMatch
    similarity: float
    fallback: bool = False
    empty: bool = False
    turned: bool = False
    distinct: float = math.inf
    unsettled: bool = False
    reference_stars: Stars = field(default_factory=Stars)
    frame_stars: Stars = field(default_factory=Stars)
    misfit: tuple[float, float] = (0.0, 0.0)
    lone: bool = False
    matched: int = 0
    looked: bool = False
    area: float = math.inf

    def sigmas(self) -> tuple[float, float]:
        """Each axis's uncertainty with its misfit in it."""
        return math.hypot(self.x.sigma, self.misfit[0]), math.hypot(self.y.sigma, self.misfit[1])


def judge(evidence: Evidence, options: MeasureOptions) -> tuple[Reason, str]:
    """The verdict on ``evidence``: ``(Reason.TRUSTED, "")`` or the first refusal and its words.

    The checks, in order: an empty frame; a 2-D match standing clearly above the
    next best place; each axis (a peak at the edge of the search or none, its
    significance, its sign, its uncertainty); more light than the reference lining
    up only weakly; the strips' 2-D agreement (unless the pixels measured a turn);
    a finite shift; the reference's stars, then the frame's, where the motion puts
    them; the uncertainty with the misfit of the projections in it.
    """
    for check in (_empty, _distinct, _axes, _two_d, _finite, _stars, _misfit):
        code, words = check(evidence, options)
        if code is not Reason.TRUSTED:
            return code, words
    return Reason.TRUSTED, ""


def _empty(evidence: Evidence, options: MeasureOptions) -> tuple[Reason, str]:
    if evidence.empty:
        return Reason.EMPTY, "the frame is empty: all its pixels have the same value"
    return Reason.TRUSTED, ""


def _axes(evidence: Evidence, options: MeasureOptions) -> tuple[Reason, str]:
    """Each axis's refusal, both said; the code is the first axis's refused."""
    refused = [
        verdict
        for name, axis in (("x", evidence.x), ("y", evidence.y))
        if (verdict := _axis(name, axis, options, evidence.unsettled))[0] is not Reason.TRUSTED
    ]
    if not refused:
        return Reason.TRUSTED, ""
    return refused[0][0], "; ".join(words for _, words in refused)


def _axis(
    name: str, axis: AxisMatch, options: MeasureOptions, unsettled: bool = False
) -> tuple[Reason, str]:
    if axis.at_edge:
        words = f"the correlation peaks at the edge of the search range (±{axis.reach} px)"
        return Reason.BEYOND_SEARCH, f"{name}: {words}"
    if not math.isfinite(axis.shift):
        words = (
            "no correlation peak within the search range: the stars moved farther than "
            "max_shift, or the frame does not match the reference"
        )
        return Reason.BEYOND_SEARCH, f"{name}: {words}"
    if axis.significance < options.min_significance:
        shown = shown_against(axis.significance, options.min_significance, 1)
        words = (
            f"no clear correlation peak (significance {shown}, need "
            f"{options.min_significance:g}): no stars, another field, or thick cloud"
        )
        return Reason.NO_PEAK, f"{name}: {words}"
    if not axis.amplitude > 0:
        return Reason.UNLIKE, f"{name}: the frame does not resemble the reference"
    if not axis.sigma <= options.max_sigma:
        why = (
            "the stars changed shape (the fit on the pixels did not settle)"
            if unsettled
            else f"too little starlight (flux ratio {axis.amplitude:.2f})"
        )
        return Reason.UNCERTAIN, _too_uncertain(name, axis.sigma, options, why)
    return Reason.TRUSTED, ""


def _too_uncertain(name: str, sigma: float, options: MeasureOptions, why: str) -> str:
    shown = shown_against(sigma, options.max_sigma)
    return f"{name}: too uncertain (±{shown} px, limit {options.max_sigma:g} px): {why}"


def _misfit(evidence: Evidence, options: MeasureOptions) -> tuple[Reason, str]:
    """Each axis's uncertainty, its projections' misfit in it, within ``max_sigma``."""
    refused = []
    for name, sigma, misfit in zip("xy", evidence.sigmas(), evidence.misfit, strict=True):
        if misfit and not sigma <= options.max_sigma:
            why = (
                "the frame's strips and its projections disagree (a crowded field, stars "
                "that changed, or a turn)"
            )
            refused.append(_too_uncertain(name, sigma, options, why))
    if not refused:
        return Reason.TRUSTED, ""
    return Reason.UNCERTAIN, "; ".join(refused)


def _distinct(evidence: Evidence, options: MeasureOptions) -> tuple[Reason, str]:
    """A 2-D match must stand clearly above every other place the frame could be."""
    if evidence.distinct >= options.min_distinct:
        return Reason.TRUSTED, ""
    shown = shown_against(evidence.distinct, options.min_distinct)
    return Reason.AMBIGUOUS, (
        f"another place lines up almost as well in 2-D (the best correlation peak is {shown}x "
        f"the next, need {options.min_distinct:g}x): {_ANOTHER}"
    )


def _two_d(evidence: Evidence, options: MeasureOptions) -> tuple[Reason, str]:
    """The strips' agreement, when they can judge (no turn measured, enough strips, no
    stars matched one to one: faint stars line up better than noisy strips say)."""
    similarity = evidence.similarity
    if evidence.turned or evidence.matched or math.isnan(similarity):
        return Reason.TRUSTED, ""
    brighter = max(evidence.x.amplitude, evidence.y.amplitude)
    if brighter > options.max_brighter and similarity < options.clear_similarity:
        return Reason.WRONG_MATCH, (
            f"the matched sky holds {brighter:.1f}x the reference's starlight but the stars "
            f"line up only weakly in 2-D (similarity {similarity:.2f}; with more than "
            f"{options.max_brighter:g}x it must be >= {options.clear_similarity:g}): a wrong match?"
        )
    if evidence.fallback and similarity < options.clear_similarity:
        shown = shown_against(similarity, options.clear_similarity)
        return Reason.NOT_ALIGNED, (
            f"the frame's stars line up with the reference's only at lags found after the "
            f"highest peaks failed, and then not clearly (similarity {shown}, need "
            f"{options.clear_similarity:g}): a dense field and a large shift, or {_ANOTHER}"
        )
    if similarity < options.min_similarity:
        shown = shown_against(similarity, options.min_similarity)
        return Reason.NOT_ALIGNED, (
            f"the frame's stars do not line up with the reference's in 2-D (similarity "
            f"{shown}, need {options.min_similarity:g}): {_ANOTHER}"
        )
    return Reason.TRUSTED, ""


def _finite(evidence: Evidence, options: MeasureOptions) -> tuple[Reason, str]:
    if math.isfinite(evidence.x.shift) and math.isfinite(evidence.y.shift):
        return Reason.TRUSTED, ""
    return Reason.NOT_FINITE, "the shift is not a finite number"


def _stars(evidence: Evidence, options: MeasureOptions) -> tuple[Reason, str]:
    """Each frame's brightest stars must be found in the other where the motion puts them.

    Enough of them, and more than one where the frame has more than one: a single
    star in common cannot tell the same field moved from another one.
    """
    need = options.min_found
    stars = evidence.reference_stars
    if stars.known and not stars.inside:
        return Reason.STARS_MISSING, (
            f"none of the reference's {stars.known} brightest stars lies inside the frame where "
            f"the motion puts them: too little in common, {_ANOTHER}"
        )
    for code, stars, whose, where in (
        (Reason.STARS_MISSING, evidence.reference_stars, "the reference's", "in the frame"),
        (Reason.STARS_UNKNOWN, evidence.frame_stars, "the frame's", "in the reference"),
    ):
        if stars.asked and stars.share < need:
            return code, (
                f"{whose} brightest stars are not {where} where the motion puts them (found "
                f"{stars.found} of {stars.asked}, need {need:.0%}): {_ANOTHER}"
            )
        fewest = min(options.min_stars, stars.known)
        if stars.asked and stars.found < fewest:
            return code, (
                f"only {stars.found} of {whose} {stars.known} brightest stars {where} where the "
                f"motion puts them (need {fewest}; min_stars={options.min_stars}): too few in "
                f"common to tell the field, {_ANOTHER}"
            )
    return _lone_star(evidence, options)


def _lone_star(evidence: Evidence, options: MeasureOptions) -> tuple[Reason, str]:
    """A match that at most one star vouches for: trusted only for a small move, no brighter.

    The stars vouching are those found both ways when the frame's were looked for. One
    star of the reference and one of the frame line up at some shift whatever
    the fields. With ``n`` stars in a frame of area ``A``, a star of another field
    falls within ``r`` of a given place with a chance of about ``n pi r^2 / A``:
    such a match is trusted only within the ``r`` that makes it `_CHANCE`, and
    only when the frame holds no more than ``max_brighter`` times the reference's light.
    """
    found = evidence.reference_stars.found
    if evidence.frame_stars.asked:  # both ways (the wings of one bright star hold several)
        found = min(found, evidence.frame_stars.found)
    if max(found, evidence.matched) > 1 or not evidence.looked:
        return Reason.TRUSTED, ""
    stars = max(evidence.reference_stars.known, evidence.frame_stars.known, 1)
    reach = math.sqrt(_CHANCE * evidence.area / (math.pi * stars))
    moved = math.hypot(evidence.x.shift, evidence.y.shift)
    brighter = max(evidence.x.amplitude, evidence.y.amplitude)
    if moved <= reach and brighter <= options.max_brighter:
        return Reason.TRUSTED, ""
    return Reason.AMBIGUOUS, (
        f"at most one star vouches for the match, and a star of any field lines up with one "
        f"somewhere: trusted only within {reach:.1f} px and {options.max_brighter:g}x the "
        f"reference's light; it moved {moved:.1f} px with {brighter:.2f}x: {_ANOTHER}"
    )


def nothing_to_match(
    reference_empty: bool, reference_stars: int, frame_stars: int
) -> tuple[Reason, str] | None:
    """Why a refused measurement had nothing to match, or None when both frames show stars.

    An empty reference (constant pixels) says so; a frame or a reference with no
    star-like peak standing out of its noise is blank.
    """
    if reference_empty:
        return Reason.EMPTY, "the reference is empty: all its pixels have the same value"
    for stars, whose in ((frame_stars, "frame"), (reference_stars, "reference")):
        if stars == 0:
            return Reason.BLANK, (
                f"the {whose} shows no stars, only noise (a closed shutter, a dark, thick "
                f"cloud or a lost focus?)"
            )
    return None


def shown_against(value: float, limit: float, fewest: int = 2) -> str:
    """``value`` with the fewest decimals (at least ``fewest``) that do not print it as ``limit``.

    0.499 against a limit of 0.5 is "0.499", not "0.50".
    """
    for digits in range(fewest, 7):
        text = f"{value:.{digits}f}"
        if float(text) != float(f"{limit:g}"):
            return text
    return f"{value:.{fewest}f}"  # equal to the limit (or not a number)
