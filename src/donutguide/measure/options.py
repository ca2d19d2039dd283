"""Options of the measurement, kept together in one frozen dataclass."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from donutguide.errors import InputError

__all__ = ["ESTIMATORS", "REFINEMENTS", "MeasureOptions"]

ESTIMATORS = ("fourier", "parabola", "gaussian")
REFINEMENTS = ("pixels", "projections")


def _is_pixel(point) -> bool:
    """Whether ``point`` is two finite numbers."""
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
        Largest one-sigma uncertainty, in pixels, that is trusted.
    min_similarity : float
        Smallest 2-D agreement of the frame's strips with the reference's once
        shifted (see `Shift.similarity`) that is trusted; it rejects another
        field whose brightest stars happen to share rows or columns.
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
    """

    max_shift: float | None = None
    min_significance: float = 5.0
    max_sigma: float = 0.15
    min_similarity: float = 0.5
    repair_defects: bool = True
    defect_threshold: float = 8.0
    defect_sharpness: float = 8.0
    fixed_pattern: bool = True
    estimator: str = "fourier"
    lowpass: float | None = 0.2
    refine: str = "projections"
    guide_point: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.estimator not in ESTIMATORS:
            msg = f"estimator must be one of {ESTIMATORS}, got {self.estimator!r}"
            raise InputError(msg)
        if self.refine not in REFINEMENTS:
            msg = f"refine must be one of {REFINEMENTS}, got {self.refine!r}"
            raise InputError(msg)
        for name in ("min_significance", "max_sigma", "defect_threshold", "defect_sharpness"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not value > 0:
                msg = f"{name} must be a positive number, got {value!r}"
                raise InputError(msg)
        if self.lowpass is not None and not 0 < self.lowpass:
            msg = f"lowpass must be > 0 (cycles per pixel) or None, got {self.lowpass!r}"
            raise InputError(msg)
        if self.guide_point is not None and not _is_pixel(self.guide_point):
            msg = (
                f"guide_point must be a pixel (x, y): two finite numbers, got {self.guide_point!r}"
            )
            raise InputError(msg)
        if self.max_shift is not None and not self.max_shift > 0:
            msg = f"max_shift must be a positive number of pixels or None, got {self.max_shift!r}"
            raise InputError(msg)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """Return the option names, for splitting keyword arguments."""
        return tuple(f.name for f in fields(cls))
