"""FITS/IRAF image sections such as ``[17:528,1:520]``."""

from __future__ import annotations

import re

from donutguide.errors import InputError

__all__ = ["parse_section"]

_SECTION = re.compile(r"^\s*\[\s*(\d+)\s*:\s*(\d+)\s*,\s*(\d+)\s*:\s*(\d+)\s*\]\s*$")


def parse_section(text: str) -> tuple[slice, slice]:
    """Return ``(rows, cols)`` slices for a 1-based, inclusive ``[x1:x2,y1:y2]``.

    Examples
    --------
    >>> parse_section("[17:528,1:520]")
    (slice(0, 520, None), slice(16, 528, None))
    """
    match = _SECTION.match(str(text))
    if match is None:
        msg = f"cannot read image section {text!r}: expected the FITS form '[x1:x2,y1:y2]'"
        raise InputError(msg)
    x1, x2, y1, y2 = (int(v) for v in match.groups())
    if min(x1, x2, y1, y2) < 1:
        msg = f"image section {text!r} starts below 1: FITS sections count pixels from 1"
        raise InputError(msg)
    return slice(min(y1, y2) - 1, max(y1, y2)), slice(min(x1, x2) - 1, max(x1, x2))
