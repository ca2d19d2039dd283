"""Options of the measurement, kept together in one frozen dataclass."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields

import numpy as np

from donutguide.errors import InputError

__all__ = ["ESTIMATORS", "REFINEMENTS", "MeasureOptions"]

ESTIMATORS = ("fourier", "parabola", "gaussian")
REFINEMENTS = ("pixels", "projections")


def _is_pixel(point) -> bool:
    """Whether ``point`` is two finite numbers."""
    if isinstance(point, (str, bytes)):
        return False
    try:
        values = [float(v) for v in point]
    except (TypeError, ValueError):
        return False
    return len(values) == 2 and all(math.isfinite(v) for v in values)


@dataclass(frozen=True)
class MeasureOptions:
    """How a shift is measured, once the pixels to use are chosen.

    Parameters
    ----------
    max_shift : float or None
        Largest star motion searched for, per axis, in pixels. None: half the
        length of the axis.
    min_significance : float
        Smallest correlation-peak significance (see `Shift`) that is trusted.
    max_sigma : float
        Largest one-sigma uncertainty, in pixels, that is trusted. The default,
        half a pixel, trusts faint fields measured to a few tenths of a pixel (they
        still steer the mount the right way); an answer less precise than 0.15 px
        is matched in 2-D too, and the more precise one kept.
    min_similarity : float
        Smallest 2-D agreement of the frame's strips with the reference's once
        shifted (see `Shift.similarity`) that is trusted; it rejects another
        field whose brightest stars happen to share rows or columns.
    clear_similarity : float
        The 2-D agreement a doubtful match must reach: one found only after the
        highest correlation peaks failed the check, one holding more than
        ``max_brighter`` times the reference's starlight, or a second answer found
        without the frame's edges.
    max_brighter : float
        Frame starlight over the reference's beyond which the match must line up
        clearly (a bright star of another field can outweigh a whole field).
    min_found : float
        Share of each frame's brightest stars that the other must show where the
        measured motion puts them (from 0 to 1).
    min_distinct : float
        When the projections fail and the frame is matched in 2-D (faint or banded
        fields), how many times higher than the next its correlation peak must be.
    min_stars : int
        Stars of a frame that must be found so in the other, when it has that many
        (1: a single star in common is enough, as for a guide box on one star).
    repair_defects : bool
        Find pixels sharper than any star (cosmic rays, hot pixels) and remove
        them from the projections.
    defect_threshold : float
        A defect candidate stands this many noise sigmas above the sky.
    defect_sharpness : float
        A candidate is a defect when it exceeds the third brightest of its 8
        neighbours by this factor (stars of FWHM >= 1 px stay below ~6.5).
    fixed_pattern : bool
        Remove column and row patterns present along the whole frame (hot
        columns, bias banding) and the smooth sky before correlating.
    estimator : str
        Sub-pixel peak estimator: ``"fourier"`` (band-limited interpolation of
        the correlation, refined by Newton steps; the default, chosen by
        measurement: see ``benchmarks/bench_subpixel.py``), ``"parabola"`` (the
        paper's 3-point fit) or ``"gaussian"`` (3-point fit to the logarithm).
    lowpass : float or None
        Gaussian low-pass applied to the correlation of the projections, as the
        frequency (cycles per pixel) where its weight falls to 1/e; None: none.
    refine : str
        ``"pixels"`` (the default): refined on the pixels near the stars (most
        precise; it measures `Shift.rotation` and `Shift.scale` and allows for a
        change of seeing); ``"projections"``: the sub-pixel shift from the
        projections alone (the paper's method, faster; a turn is measured only
        when it explains a refusal).
    guide_point : (float, float) or None
        The pixel (x, y) whose motion `Shift.x` and `Shift.y` report, the science
        target's, in the whole frame's pixels; None: the frame centre. It differs
        from the centre's motion only when the field turns or changes scale.
    """

    max_shift: float | None = None
    min_significance: float = 5.0
    max_sigma: float = 0.5
    min_similarity: float = 0.5
    clear_similarity: float = 0.7
    max_brighter: float = 2.0
    min_found: float = 0.8
    min_stars: int = 3
    min_distinct: float = 2.0
    repair_defects: bool = True
    defect_threshold: float = 8.0
    defect_sharpness: float = 8.0
    fixed_pattern: bool = True
    estimator: str = "fourier"
    lowpass: float | None = 0.2
    refine: str = "pixels"
    guide_point: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.estimator not in ESTIMATORS:
            msg = f"estimator must be one of {ESTIMATORS}, got {self.estimator!r}"
            raise InputError(msg)
        if self.refine not in REFINEMENTS:
            msg = f"refine must be one of {REFINEMENTS}, got {self.refine!r}"
            raise InputError(msg)
        if self.guide_point is not None and not _is_pixel(self.guide_point):
            msg = (
                f"guide_point must be a pixel (x, y): two finite numbers, got {self.guide_point!r}"
            )
            raise InputError(msg)
        for name in ("min_significance", "defect_threshold", "defect_sharpness"):
            _check_number(name, getattr(self, name), "a positive number", minimum=0.0)
        if self.max_sigma != math.inf:  # inf: no limit on the uncertainty
            _check_number("max_sigma", self.max_sigma, "a positive number or inf (no limit)")
        for name in ("min_similarity", "clear_similarity", "min_found"):
            _check_number(name, getattr(self, name), "a number from 0 to 1", maximum=1.0)
        _check_number("max_brighter", self.max_brighter, "a positive number")
        _check_number("min_distinct", self.min_distinct, "a number above 1", minimum=1.0)
        stars = self.min_stars
        whole = isinstance(stars, (int, np.integer)) and not isinstance(stars, (bool, np.bool_))
        if not (whole and stars >= 1):
            msg = f"min_stars must be a whole number >= 1, got {self.min_stars!r}"
            raise InputError(msg)
        if self.lowpass is not None:
            _check_number("lowpass", self.lowpass, "> 0 (cycles per pixel) or None", minimum=0.0)
        if self.max_shift is not None:
            _check_number("max_shift", self.max_shift, "a positive number of pixels or None")
        for name in ("repair_defects", "fixed_pattern"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                msg = f"{name} must be True or False, got {getattr(self, name)!r}"
                raise InputError(msg)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """Return the option names, for splitting keyword arguments."""
        return tuple(f.name for f in fields(cls))


def _check_number(
    name: str, value, expected: str, *, minimum: float = 0.0, maximum: float | None = None
) -> None:
    """Raise `InputError` unless ``value`` is a finite real number above ``minimum``.

    With a ``maximum``, the range is closed: ``minimum <= value <= maximum``.
    """
    real = isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
    if real and math.isfinite(value):
        closed = maximum is not None and minimum <= value <= maximum
        if closed or (maximum is None and value > minimum):
            return
    msg = f"{name} must be {expected}, got {value!r}"
    raise InputError(msg)
