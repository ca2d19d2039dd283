"""A drop-in for the original ``donuts`` package's `Donuts` class.

Existing scripts switch by changing one import::

    from donutguide.compat import Donuts     # was: from donuts import Donuts

Differences from the original: the shift is measured by donutguide's engine on
the projections, as the original measures it (``refine="projections"``: its answers
stay within its own tests' 0.1 px of the original's; `donutguide.Reference` refines
on the pixels and measures turns), with no tile background map (``normalise``,
``subtract_bkg``, ``downweight_edges`` and ``ntiles`` are accepted and ignored,
since offsets, scale and sky do not change the result), and the returned object
also says whether the measurement can be trusted (``ok``, ``reason``). As in the
original, ``x`` and ``y`` are the *correction* (the negative of the star motion),
as astropy Quantities in pixels.

``image_class`` is honoured as far as it can be without the original's
internals: each file's pixels and header are handed to ``image_class(data,
header)``, its ``preconstruct_hook()`` and then its ``postconstruct_hook()`` are
called (an exception in either stops the construction, as in the original), and
the pixels measured are the object's ``raw_image`` when it is an array (so a hook
that edits them is followed). There are no intermediate trimmed or
background-subtracted regions for a hook to see: donutguide prepares a frame in
one pass inside its engine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from astropy import units as u

from donutguide.errors import InputError
from donutguide.frames import Frame
from donutguide.io import as_frame
from donutguide.reference import Reference

__all__ = ["Donuts", "DonutsShift", "Image"]


@dataclass(frozen=True)
class DonutsShift:
    """The original's result: corrections ``x`` and ``y`` (Quantity, pixels)."""

    x: u.Quantity
    y: u.Quantity
    ok: bool
    reason: str


class Image:
    """The smallest base for an ``image_class``: pixels, header and two hooks.

    Parameters
    ----------
    data : ndarray
        The pixels of the file (a masked array when a pixel mask is given).
    header : mapping or None
        The file's header; ``{}`` when None.
    """

    def __init__(self, data, header=None):
        self.raw_image = data
        self.header = header if header is not None else {}
        self.x = None
        self.y = None

    def preconstruct_hook(self) -> None:
        """Called before the frame is prepared; override to edit ``raw_image``."""

    def postconstruct_hook(self) -> None:
        """Called after the frame is prepared, before it is measured."""


class Donuts:
    """Measure shifts of images against a reference, with the original's arguments.

    Parameters are those of ``donuts.Donuts`` 0.4.0; see the module docstring for
    which ones change nothing here and for what ``image_class`` does.

    Raises
    ------
    MissingFileError
        When ``refimage`` does not exist (an `InputError` and a `FileNotFoundError`).
    InputError
        When a file cannot be read or an option cannot be used.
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
        image_class=Image,
    ):
        if scan_direction not in ("x", "y"):
            msg = f"scan_direction must be 'x' or 'y', got {scan_direction!r}"
            raise InputError(msg)
        self.exposure, self.normalise, self.subtract_bkg = exposure, normalise, subtract_bkg
        self.downweight_edges, self.ntiles, self.border = downweight_edges, ntiles, border
        self.image_ext, self.image_class = image_ext, image_class
        self.image_pixel_mask = image_pixel_mask
        frame = self._construct(refimage)
        region = calculation_area_override
        prescan = overscan = 0
        if scan_direction == "x":
            prescan, overscan = prescan_width, overscan_width
        elif prescan_width or overscan_width:
            region = self._rows(frame.data.shape, prescan_width, overscan_width, region)
        self.reference = Reference(
            frame,
            prescan=prescan,
            overscan=overscan,
            border=border,
            region=tuple(region) if region is not None else None,
            mask=image_pixel_mask,
            trim=False,
            refine="projections",
        )

    @staticmethod
    def _rows(shape, prescan, overscan, region):
        height, width = shape
        y0, y1, x0, x1 = region if region is not None else (0, height, 0, width)
        return (max(y0, prescan), min(y1, height - overscan), x0, x1)

    def _construct(self, image) -> Frame:
        """Read ``image`` and pass it through ``image_class`` and its hooks, if given."""
        frame = as_frame(image, self.image_ext)
        if self.image_class is Image:
            return frame  # the base class changes nothing
        data = frame.data
        if self.image_pixel_mask is not None and not isinstance(self.image_pixel_mask, str):
            data = np.ma.array(data, mask=self.image_pixel_mask, fill_value=0)
        custom = self.image_class(data, frame.header)
        custom.preconstruct_hook()
        custom.postconstruct_hook()
        pixels = getattr(custom, "raw_image", None)
        if isinstance(pixels, np.ndarray):
            frame = as_frame(Frame(np.ma.getdata(pixels), frame.header, frame.path, frame.hdu))
        return frame

    def print_summary(self) -> None:
        """Print the settings, in the original's words where they still apply."""
        window = self.reference.window
        print("Data Summary:")
        print(f"\tExcluding a border of {self.border:d} pixels")
        print(
            f"\tMeasuring rows {window.y0}:{window.y1} and columns {window.x0}:{window.x1} "
            f"of a {self.reference.shape[1]} x {self.reference.shape[0]} frame"
        )
        if self.subtract_bkg:
            print("Background Subtraction Summary:")
            print(
                f"\tUsing {self.ntiles:d} x {self.ntiles:d} grid of tiles: accepted for "
                "compatibility; donutguide fits one smooth sky surface instead"
            )

    def measure_shift(self, checkimage_filename) -> DonutsShift:
        """The correction that brings ``checkimage_filename`` back onto the reference."""
        shift = self.reference.measure(self._construct(checkimage_filename))
        return DonutsShift(-shift.x * u.pixel, -shift.y * u.pixel, shift.ok, shift.reason)
