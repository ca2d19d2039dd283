"""Layer 1, measurement: pure numpy/scipy, no I/O, no time, no mount.

Its sub-packages are the stages a frame meets, in order (`engine` draws them):
``clean/`` (sky, gradients, fixed pattern and sharp defects out: clean X and Y
projections, and the frame's starlight), ``coarse/`` (the projections
cross-correlated with the reference's by FFT without wrap-around; for faint,
sparse or turned fields the match by stars and the 2-D match), ``refine/`` (to
sub-pixel on the common sky, the strips and the pixels near stars) and ``judge/``
(the verdict, and in `judge.choices` every rule that chooses between answers).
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
