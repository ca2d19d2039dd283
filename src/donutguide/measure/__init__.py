"""Layer 1, measurement: pure numpy/scipy, no I/O, no time, no mount.

Frames are reduced to clean X and Y projections (sky, gradients, fixed pattern
and sharp defects removed), cross-correlated with the reference's by FFT
without wrap-around, and the peaks refined to sub-pixel.
"""

from donutguide.measure.coarse.subpixel import parabola_peak
from donutguide.measure.engine import ProjectionReference
from donutguide.measure.options import ESTIMATORS, MeasureOptions
from donutguide.measure.profiles import profile_shift, shift_image
from donutguide.measure.shift import Reason, Shift

__all__ = [
    "ESTIMATORS",
    "MeasureOptions",
    "ProjectionReference",
    "Reason",
    "Shift",
    "parabola_peak",
    "profile_shift",
    "shift_image",
]
