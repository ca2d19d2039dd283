"""Reading frames and masks from FITS files and arrays."""

from donutguide.io.fits import read_frame
from donutguide.io.images import as_frame, as_mask
from donutguide.io.sections import parse_section

__all__ = ["as_frame", "as_mask", "parse_section", "read_frame"]
