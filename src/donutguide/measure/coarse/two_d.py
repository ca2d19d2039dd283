"""The evidence of a 2-D match, for frames whose projections find no precise peak.

The cleaned frames are matched in 2-D (`coarse`); the projections of the sky both
frames cover refine that match where they can (`CoarseMatch.axes`), and the
strips' agreement is taken at it. A faint frame that the pixels' fit would
measure precisely, where the projections alone do not, is sent here too when the frames
share a detector pattern (`pattern_may_pull`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from donutguide.measure.clean.detector import detector_spike
from donutguide.measure.clean.projections import Projections
from donutguide.measure.coarse.binned import coarse_match
from donutguide.measure.judge.agreement import similarity
from donutguide.measure.judge.verdict import Evidence, judge
from donutguide.measure.options import MeasureOptions
from donutguide.measure.refine.common_sky import refine_on_common_sky
from donutguide.measure.refine.tiles import clean_frame
from donutguide.measure.shift import Reason

__all__ = ["FAINT", "faint", "pattern_may_pull", "two_d_evidence"]

FAINT = 0.15  # px: projections no more precise than this find a frame faint (see `faint`)


def two_d_evidence(
    reference: Projections, frame: Projections, clean: np.ndarray, options: MeasureOptions
) -> tuple[Evidence, bool] | None:
    """The 2-D match's evidence, and whether the frames share a detector pattern.

    Parameters
    ----------
    reference, frame : Projections
        The reference's and the frame's projections (their pixels, sky, patterns).
    clean : ndarray
        The reference's pixels cleaned (`clean_frame`).
    options : MeasureOptions

    Returns
    -------
    (Evidence, bool) or None
        None when the frames are too small to match in 2-D or no motion is found.
    """
    reach = options.max_shift or 0.5 * max(reference.pixels.shape)
    noise = (reference.sky.noise, frame.sky.noise)
    coarse = coarse_match(clean, clean_frame(frame), reach, noise)
    if coarse is None or not np.isfinite(coarse.x + coarse.y):
        return None
    along = refine_on_common_sky(reference, frame, (coarse.x, coarse.y), options)
    along_x, along_y = coarse.axes(*along)
    agreement = similarity(reference, frame, along_x.shift, along_y.shift)
    return Evidence(along_x, along_y, agreement, distinct=coarse.distinct), coarse.pattern


def pattern_may_pull(
    evidence: Evidence,
    clean: Callable[[], np.ndarray],
    frame: Projections,
    options: MeasureOptions,
) -> bool:
    """Whether a detector pattern both frames share may have pulled the pixels' fit.

    Asked only of a frame the projections alone (``evidence``) find faint (`faint`):
    the pixels' fit then rests on little starlight, and a pattern fixed at the
    same pixels of both frames (`fixed`) pulls it toward no motion. ``clean`` gives
    the reference's pixels cleaned, called only for such a frame (it cleans the whole
    frame, which the other frames need not pay for).
    """
    if not faint(evidence, options):
        return False
    return detector_spike(clean(), clean_frame(frame)) > 0


def faint(evidence: Evidence, options: MeasureOptions) -> bool:
    """Whether the projections find no clear peak, or one no more precise than `FAINT`."""
    strict = replace(options, max_sigma=min(options.max_sigma, FAINT))
    return judge(evidence, strict)[0] in (Reason.UNCERTAIN, Reason.NO_PEAK)
