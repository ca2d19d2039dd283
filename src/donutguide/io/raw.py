"""The fast way in: a plain or gzip FITS file whose primary HDU is a 2-D image.

The header is parsed by astropy; the pixels are read straight from the file
into native byte order, unscaled, in one copy. Anything else (compression,
extensions, a BSCALE other than 1) is left to astropy.
"""

from __future__ import annotations

import os
import zlib

import numpy as np
from astropy.io import fits

from donutguide.errors import InputError

__all__ = ["read_plain_primary"]

_BLOCK = 2880
_TYPES = {8: ">u1", 16: ">i2", 32: ">i4", 64: ">i8", -32: ">f4", -64: ">f8"}


def _header_end(buffer: bytes) -> int:
    """Bytes up to the end of the header block holding the END card, or -1."""
    for start in range(0, len(buffer) - 79, 80):
        if buffer[start : start + 8] == b"END     ":
            return -(-(start + 80) // _BLOCK) * _BLOCK
    return -1


def _parse(header, path: str, offset: int, available: int):
    """Shape and dtype of a plain 2-D primary image, or None if it is not one."""
    if header.get("NAXIS") != 2 or header.get("BSCALE", 1.0) != 1.0:
        return None
    dtype = _TYPES.get(header.get("BITPIX"))
    if dtype is None or header.get("GROUPS", False):
        return None
    shape = (int(header["NAXIS2"]), int(header["NAXIS1"]))
    needed = offset + shape[0] * shape[1] * np.dtype(dtype).itemsize
    if available < needed:
        msg = (
            f"{path} is truncated: its header declares a {shape[1]}×{shape[0]} image "
            f"({needed} bytes with the header) but the file has {available} bytes"
        )
        raise InputError(msg)
    return shape, np.dtype(dtype)


def _native(data: np.ndarray) -> np.ndarray:
    if data.dtype.isnative:
        return data
    if data.flags.writeable:  # swap in place: one buffer, no second copy
        return data.byteswap(inplace=True).view(data.dtype.newbyteorder("="))
    return data.astype(data.dtype.newbyteorder("="))


def read_plain_primary(path: str):
    """Return ``(data, header)`` for a plain (or gzip) 2-D primary image, or None."""
    with open(path, "rb") as handle:
        start = handle.read(6)
        if start[:2] == b"\x1f\x8b":
            return _read_gzip(path, handle)
        if start != b"SIMPLE":
            return None
        handle.seek(0)
        try:
            header = fits.Header.fromfile(handle)
        except Exception:
            return None
        offset = -(-handle.tell() // _BLOCK) * _BLOCK
    layout = _parse(header, path, offset, os.path.getsize(path))
    if layout is None:
        return None
    shape, dtype = layout
    data = np.fromfile(path, dtype=dtype, count=shape[0] * shape[1], offset=offset)
    return _native(data.reshape(shape)), header


def _read_gzip(path: str, handle):
    handle.seek(0)
    try:
        buffer = zlib.decompress(handle.read(), 31)
    except zlib.error:
        return None  # truncated or not gzip after all: astropy will say what is wrong
    if buffer[:6] != b"SIMPLE":
        return None
    end = _header_end(buffer)
    if end < 0:
        return None
    try:
        header = fits.Header.fromstring(buffer[:end].decode("ascii", "replace"))
    except Exception:
        return None
    layout = _parse(header, path, end, len(buffer))
    if layout is None:
        return None
    shape, dtype = layout
    data = np.frombuffer(buffer, dtype=dtype, count=shape[0] * shape[1], offset=end)
    return _native(data.reshape(shape)), header
