"""The evidence of a 2-D match, for frames whose projections find no precise peak.

The cleaned frames are matched in 2-D (`binned`); the projections of the sky both
frames cover refine that match where they can (`CoarseMatch.axes`), and the
strips' agreement is taken at it. A faint frame that the pixels' fit would
measure precisely, where the projections alone do not, is sent here too when the frames
share a detector pattern (`choices.pattern_may_pull`).
"""

from __future__ import annotations

import numpy as np

from donutguide.measure.clean.projections import Projections
from donutguide.measure.clean.starlight import starlight
from donutguide.measure.coarse.binned import coarse_match
from donutguide.measure.judge.agreement import similarity
from donutguide.measure.judge.choices import two_d_axes
from donutguide.measure.judge.verdict import Evidence
from donutguide.measure.options import MeasureOptions
from donutguide.measure.refine.common_sky import refine_on_common_sky

__all__ = ["two_d_evidence"]


def two_d_evidence(
    reference: Projections, frame: Projections, clean: np.ndarray, options: MeasureOptions
) -> tuple[Evidence, bool] | None:
    """The 2-D match's evidence, and whether the frames share a detector pattern.

    Parameters
    ----------
    reference, frame : Projections
        The reference's and the frame's projections (their pixels, sky, patterns).
    clean : ndarray
        The reference's `starlight`.
    options : MeasureOptions

    Returns
    -------
    (Evidence, bool) or None
        None when the frames are too small to match in 2-D or no motion is found.
    """
    reach = options.max_shift or 0.5 * max(reference.pixels.shape)
    noise = (reference.sky.noise, frame.sky.noise)
    coarse = coarse_match(clean, starlight(frame), reach, noise)
    if coarse is None or not np.isfinite(coarse.x + coarse.y):
        return None
    along = refine_on_common_sky(reference, frame, (coarse.x, coarse.y), options)
    along_x, along_y = two_d_axes(coarse, *along)
    agreement = similarity(reference, frame, along_x.shift, along_y.shift)
    return Evidence(along_x, along_y, agreement, distinct=coarse.distinct), coarse.pattern
