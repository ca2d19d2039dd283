"""Whether the pixels of a FITS file that read are finished and usable.

A file can read as a FITS image before its camera program is done with it: some programs
write it at its full size first (header and zeros) and fill the pixels in over a few
seconds. `zero_tail` marks such a file; `blank` names pixels that can never be guided on.
"""

from __future__ import annotations

import numpy as np

from donutguide.frames import Frame

__all__ = ["ZERO_TAIL_WAIT", "blank", "zero_tail"]

ZERO_TAIL_WAIT = 5.0
"""Seconds a file whose last row is all zeros must stand still before it is read."""


def zero_tail(frame: Frame) -> bool:
    """Whether the last row of the image is all zeros, the mark of a file still filling.

    Some camera programs write the file at its full size first (header and zeros) and fill
    the pixels in after; the last row written is the last in the file. A real frame may
    end in zeros too (a dead row): it is only waited for, never refused.
    """
    data = frame.data
    return data.ndim >= 2 and data.size > 0 and not data[-1].any()


def blank(frame: Frame) -> str:
    """Why the pixels of a frame that read are unusable, or ''."""
    data = frame.data
    if data.size == 0:
        return f"{frame.name} holds an empty image of shape {data.shape}"
    if data.dtype.kind == "f":
        finite = np.isfinite(data)
        if not finite.any():
            return f"{frame.name} holds no finite pixel (all NaN or infinite)"
        data = data[finite]
    low, high = data.min(), data.max()
    if low == high:
        return f"{frame.name} is blank: every pixel is {low} (a failed download?)"
    return ""
