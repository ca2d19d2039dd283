"""donutguide: science-frame autoguiding and image alignment with DONUTS.

The public face: a `Reference` built once per field, `measure_shift` for a
single pair, the `Shift` they return, and the errors.
"""

from donutguide.errors import DonutguideError, DonutguideWarning, InputError, MissingFileError
from donutguide.measure import MeasureOptions, Reason, Shift
from donutguide.reference import Reference, measure_shift

__version__ = "0.1.0"

__all__ = [
    "DonutguideError",
    "DonutguideWarning",
    "InputError",
    "MeasureOptions",
    "MissingFileError",
    "Reason",
    "Reference",
    "Shift",
    "__version__",
    "measure_shift",
]
