"""Which pixels of a frame to measure: trimming, border and sub-region."""

from __future__ import annotations

from dataclasses import dataclass

from donutguide.errors import InputError

__all__ = ["Window", "choose_window"]


@dataclass(frozen=True)
class Window:
    """A rectangle of the full frame, 0-based and half-open, numpy order."""

    y0: int
    y1: int
    x0: int
    x1: int

    @property
    def slices(self) -> tuple[slice, slice]:
        """``(rows, cols)`` slices that cut the window out of the frame."""
        return slice(self.y0, self.y1), slice(self.x0, self.x1)

    @property
    def shape(self) -> tuple[int, int]:
        return self.y1 - self.y0, self.x1 - self.x0

    def intersect(self, other: Window) -> Window:
        """Return the overlap of two windows (possibly empty)."""
        return Window(
            max(self.y0, other.y0),
            min(self.y1, other.y1),
            max(self.x0, other.x0),
            min(self.x1, other.x1),
        )


def _region(region, shape, *, clip: bool = True) -> Window:
    """``region`` as a window; slices are clipped to ``shape`` unless ``clip`` is False."""
    if isinstance(region, tuple) and len(region) == 2 and all(isinstance(s, slice) for s in region):
        rows, cols = region
        if not clip:
            return Window(
                rows.start or 0, rows.stop or shape[0], cols.start or 0, cols.stop or shape[1]
            )
        y0, y1, _ = rows.indices(shape[0])
        x0, x1, _ = cols.indices(shape[1])
        return Window(y0, y1, x0, x1)
    try:
        y0, y1, x0, x1 = (int(v) for v in region)
    except (TypeError, ValueError) as error:
        msg = (
            f"region must be (y0, y1, x0, x1) in 0-based pixels, a pair of slices, "
            f"or a FITS section '[x1:x2,y1:y2]'; got {region!r}"
        )
        raise InputError(msg) from error
    return Window(y0, y1, x0, x1)


def _section(window: Window) -> str:
    """``window`` as a FITS section, 1-based and inclusive: ``[x1:x2,y1:y2]``."""
    return f"[{window.x0 + 1}:{window.x1},{window.y0 + 1}:{window.y1}]"


def choose_window(
    shape: tuple[int, int],
    *,
    data_section: tuple[slice, slice] | None = None,
    prescan: int = 0,
    overscan: int = 0,
    border: int = 0,
    region=None,
) -> Window:
    """Return the window of a frame of ``shape`` that is to be measured.

    Parameters
    ----------
    shape : (height, width)
        Shape of the full frame.
    data_section : (rows, cols) slices or None
        The light-sensitive area (from TRIMSEC/DATASEC or given).
    prescan, overscan : int
        Columns to drop at the left and at the right.
    border : int
        Pixels to drop at every edge of the data area.
    region : (y0, y1, x0, x1), (rows, cols) slices or None
        Sub-region in full-frame pixels (0-based, half-open), e.g. around the
        target in a wide or distorted field.
    """
    height, width = shape
    for name, value in (("prescan", prescan), ("overscan", overscan), ("border", border)):
        if int(value) != value or value < 0:
            msg = f"{name} must be a whole number of pixels >= 0, got {value!r}"
            raise InputError(msg)
    window = Window(0, height, 0, width)
    if data_section is not None:
        window = window.intersect(_region(data_section, shape))
    window = Window(window.y0, window.y1, window.x0 + int(prescan), window.x1 - int(overscan))
    border = int(border)
    window = Window(window.y0 + border, window.y1 - border, window.x0 + border, window.x1 - border)
    if region is not None:
        window = window.intersect(_region(region, shape))
    if window.y1 - window.y0 < 4 or window.x1 - window.x0 < 4:
        cuts = [f"prescan {prescan}", f"overscan {overscan}", f"border {border}"]
        if data_section is not None:
            cuts.insert(0, f"data section {_section(_region(data_section, shape))}")
        if region is not None:
            cuts.append(f"region {_section(_region(region, shape, clip=False))}")
        msg = (
            f"no pixels left to measure in a {width}×{height} frame (FITS section "
            f"[1:{width},1:{height}]) after {', '.join(cuts)}: at least 4×4 are needed"
        )
        raise InputError(msg)
    return window
