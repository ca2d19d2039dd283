"""The public entry point: a reference frame, and shifts measured against it."""

from __future__ import annotations

import dataclasses

import numpy as np

from donutguide.errors import InputError
from donutguide.frames import Frame
from donutguide.io import as_frame, as_mask, parse_section
from donutguide.measure import MeasureOptions, ProjectionReference, Shift
from donutguide.measure.clean.window import Window, choose_window
from donutguide.measure.shift import frame_centre

__all__ = ["Reference", "measure_shift"]

_SECTION_KEYWORDS = ("DATASEC", "TRIMSEC")


def _data_section(frame: Frame, trim) -> tuple[slice, slice] | None:
    """The section to keep: given, from the header (``trim=True``), or none."""
    if trim is False or trim is None:
        return None
    if trim is True:
        for keyword in _SECTION_KEYWORDS:
            value = frame.keyword(keyword)
            if value:
                return parse_section(value)
        return None
    return parse_section(trim)


def _measure_options(options: MeasureOptions | None, by_name: dict) -> MeasureOptions:
    """``options`` (default: `MeasureOptions()`) with the options given by name replaced."""
    if options is None:
        options = MeasureOptions()
    elif not isinstance(options, MeasureOptions):
        msg = f"options must be a MeasureOptions, got {type(options).__name__}"
        raise InputError(msg)
    unknown = sorted(set(by_name) - set(MeasureOptions.names()))
    if unknown:
        msg = (
            f"unknown option(s) {', '.join(unknown)}; expected region, mask, trim, prescan, "
            f"overscan, border, hdu, options or one of {', '.join(MeasureOptions.names())}"
        )
        raise InputError(msg)
    return dataclasses.replace(options, **by_name) if by_name else options


def _in_window(options: MeasureOptions, window: Window, shape) -> MeasureOptions:
    """``options`` for the engine, which sees only the window: the point whose motion is
    reported (the guide point, or the whole frame's centre) in the window's pixels."""
    point = options.guide_point
    if point is None:
        if window.shape == tuple(shape):
            return options
        point = frame_centre(shape)
    inside = (float(point[0]) - window.x0, float(point[1]) - window.y0)
    return dataclasses.replace(options, guide_point=inside)


class Reference:
    """A reference frame, reduced once so that each frame is measured cheaply.

    Parameters
    ----------
    image : ndarray, str, path-like or Frame
        The reference: a 2-D array of any integer or float dtype, or a FITS file.
    region : (y0, y1, x0, x1), (rows, cols) slices, str or None
        Sub-region to use, in full-frame pixels (0-based, half-open), or a FITS
        section string ``'[x1:x2,y1:y2]'`` (1-based, inclusive).
    mask : ndarray, str or None
        Pixels to exclude (True or non-zero = excluded), full-frame shape, as an
        array or a FITS file.
    trim : bool or str
        True: keep only the header's DATASEC/TRIMSEC when present. A FITS
        section string: keep that. False: keep everything.
    prescan, overscan : int
        Columns to drop at the left and right of the data area.
    border : int
        Pixels to drop at every edge of the data area.
    hdu : int, str or None
        HDU to read from FITS files; None: the first with a 2-D image.
    options : MeasureOptions or None
        The measurement options as one object (default: `MeasureOptions()`).
    **by_name
        Measurement options by name (``max_shift=50``...), each replacing that field
        of ``options``; see `donutguide.measure.MeasureOptions`.

    Examples
    --------
    >>> from donutguide import Reference
    >>> reference = Reference("frame-001.fits", border=16)     # doctest: +SKIP
    >>> shift = reference.measure("frame-002.fits")           # doctest: +SKIP
    >>> shift.x, shift.y, shift.ok                            # doctest: +SKIP
    """

    def __init__(
        self,
        image,
        *,
        region=None,
        mask=None,
        trim: bool | str = True,
        prescan: int = 0,
        overscan: int = 0,
        border: int = 0,
        hdu: int | str | None = None,
        options: MeasureOptions | None = None,
        **by_name,
    ):
        self.options = _measure_options(options, by_name)
        self.hdu = hdu
        frame = as_frame(image, hdu, "the reference")
        self.path = frame.path
        self.header = frame.header
        self.shape = frame.data.shape
        if isinstance(region, str):
            region = parse_section(region)
        self.window: Window = choose_window(
            self.shape,
            data_section=_data_section(frame, trim),
            prescan=prescan,
            overscan=overscan,
            border=border,
            region=region,
        )
        excluded = None
        if mask is not None:
            cut = as_mask(mask, self.shape)[self.window.slices]
            excluded = np.nonzero(cut)
        engine = _in_window(self.options, self.window, self.shape)
        self._engine = ProjectionReference(self._pixels(frame), engine, excluded)

    def _pixels(self, frame: Frame) -> np.ndarray:
        if frame.data.shape != self.shape:
            msg = (
                f"{frame.name} has shape {frame.data.shape} but the reference has {self.shape}: "
                "frames must match the reference's size (same binning and sub-frame)"
            )
            raise InputError(msg)
        return frame.data[self.window.slices]

    @property
    def signal_to_noise(self) -> float:
        """Star signal over noise of the reference (see `ProjectionReference`)."""
        return self._engine.signal_to_noise

    def stars(self, count: int = 10) -> tuple[tuple[float, float], ...]:
        """The reference's ``count`` brightest stars, brightest first, as (x, y) pixels
        of the whole frame (x = column, y = row)."""
        peaks = self._engine.peaks
        x0, y0 = self.window.x0, self.window.y0
        return tuple(
            (float(col + x0), float(row + y0))
            for row, col in zip(peaks.rows[:count], peaks.cols[:count], strict=True)
        )

    def measure(self, frame) -> Shift:
        """Return how far the stars of ``frame`` moved relative to the reference.

        Parameters
        ----------
        frame : ndarray, str, path-like or Frame
            A frame of the same size as the reference.

        Raises
        ------
        InputError
            When the frame cannot be read, is not 2-D, or differs in shape.
        """
        return self._engine.measure(self._pixels(as_frame(frame, self.hdu, "the frame")))


def measure_shift(reference, frame, **options) -> Shift:
    """Measure how far the stars of ``frame`` moved relative to ``reference``.

    A one-shot convenience: ``Reference(reference, **options).measure(frame)``.
    To measure many frames against one reference, build a `Reference` once.
    """
    if isinstance(reference, Reference):
        if options:
            msg = "options cannot be given with a ready Reference; build a new Reference instead"
            raise InputError(msg)
        return reference.measure(frame)
    return Reference(reference, **options).measure(frame)
