"""The fast way in: a plain FITS file whose primary HDU is a 2-D image.

The header is parsed by astropy; the pixels are read straight from the file
into native byte order, unscaled, in one copy. Anything else (compression,
extensions, a BSCALE other than 1) is left to astropy.
"""

from __future__ import annotations

import os

import numpy as np
from astropy.io import fits

from donutguide.errors import InputError

__all__ = ["read_plain_primary"]

_BLOCK = 2880
_TYPES = {8: ">u1", 16: ">i2", 32: ">i4", 64: ">i8", -32: ">f4", -64: ">f8"}


def read_plain_primary(path: str):
    """Return ``(data, header)`` for a plain 2-D primary image, or None if not one."""
    with open(path, "rb") as handle:
        if handle.read(6) != b"SIMPLE":
            return None
        handle.seek(0)
        try:
            header = fits.Header.fromfile(handle)
        except Exception:
            return None
        offset = -(-handle.tell() // _BLOCK) * _BLOCK
    if header.get("NAXIS") != 2 or header.get("BSCALE", 1.0) != 1.0:
        return None
    dtype = _TYPES.get(header.get("BITPIX"))
    if dtype is None or header.get("GROUPS", False):
        return None
    shape = (int(header["NAXIS2"]), int(header["NAXIS1"]))
    count = shape[0] * shape[1]
    needed = offset + count * np.dtype(dtype).itemsize
    size = os.path.getsize(path)
    if size < needed:
        msg = (
            f"{path} is truncated: its header declares a {shape[1]}×{shape[0]} image "
            f"({needed} bytes with the header) but the file has {size} bytes"
        )
        raise InputError(msg)
    data = np.fromfile(path, dtype=dtype, count=count, offset=offset).reshape(shape)
    if not data.dtype.isnative:  # swap in place: one buffer, no second copy
        data = data.byteswap(inplace=True).view(data.dtype.newbyteorder("="))
    return data, header
