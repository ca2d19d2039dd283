"""A drop-in for the original ``donuts`` package's `Donuts` class.

Existing scripts switch by changing one import::

    from donutguide.compat import Donuts     # was: from donuts import Donuts

Differences from the original: the shift is measured by donutguide's engine
(no tile background map; ``normalise``, ``subtract_bkg``, ``downweight_edges``
and ``ntiles`` are accepted and ignored, since offsets, scale and sky do not
change the result), and the returned object also says whether the measurement
can be trusted (``ok``, ``reason``). As in the original, ``x`` and ``y`` are the
*correction* (the negative of the star motion), as astropy Quantities in pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

from astropy import units as u

from donutguide.errors import InputError
from donutguide.reference import Reference

__all__ = ["Donuts", "DonutsShift"]


@dataclass(frozen=True)
class DonutsShift:
    """The original's result: corrections ``x`` and ``y`` (Quantity, pixels)."""

    x: u.Quantity
    y: u.Quantity
    ok: bool
    reason: str


class Donuts:
    """Measure shifts of images against a reference, with the original's arguments.

    Parameters are those of ``donuts.Donuts`` 0.4.0; see the module docstring for
    which ones change nothing here.
    """

    def __init__(
        self,
        refimage,
        image_ext=0,
        exposure="EXPTIME",
        normalise=True,
        subtract_bkg=True,
        downweight_edges=True,
        prescan_width=0,
        overscan_width=0,
        scan_direction="x",
        border=64,
        ntiles=32,
        calculation_area_override=None,
        image_pixel_mask=None,
    ):
        if scan_direction not in ("x", "y"):
            msg = f"scan_direction must be 'x' or 'y', got {scan_direction!r}"
            raise InputError(msg)
        self.exposure, self.normalise, self.subtract_bkg = exposure, normalise, subtract_bkg
        self.downweight_edges, self.ntiles = downweight_edges, ntiles
        region = calculation_area_override
        prescan = overscan = 0
        if scan_direction == "x":
            prescan, overscan = prescan_width, overscan_width
        elif prescan_width or overscan_width:
            region = self._rows(refimage, image_ext, prescan_width, overscan_width, region)
        self.reference = Reference(
            refimage,
            hdu=image_ext,
            prescan=prescan,
            overscan=overscan,
            border=border,
            region=tuple(region) if region is not None else None,
            mask=image_pixel_mask,
            trim=False,
        )

    @staticmethod
    def _rows(image, hdu, prescan, overscan, region):
        from donutguide.io import as_frame

        height, width = as_frame(image, hdu).data.shape
        y0, y1, x0, x1 = region if region is not None else (0, height, 0, width)
        return (max(y0, prescan), min(y1, height - overscan), x0, x1)

    def measure_shift(self, checkimage_filename) -> DonutsShift:
        """The correction that brings ``checkimage_filename`` back onto the reference."""
        shift = self.reference.measure(checkimage_filename)
        return DonutsShift(-shift.x * u.pixel, -shift.y * u.pixel, shift.ok, shift.reason)
