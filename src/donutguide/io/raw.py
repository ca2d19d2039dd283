"""The fast way in: a plain or gzip FITS file whose primary HDU is a 2-D image.

The header is parsed by astropy; the pixels are read from the file a quarter
megabyte at a time and each piece is turned into native byte order as it is
copied into the frame, unscaled: one pass over the pixels, with no second buffer
and no in-place byte swap (numpy's swap in place is three times slower than its
cast). Anything else (compression, extensions, a BSCALE other than 1) is left to
astropy.
"""

from __future__ import annotations

import os
import zlib

import numpy as np
from astropy.io import fits

from donutguide.errors import InputError
from donutguide.io.limits import check_cards, check_declared_size

__all__ = ["read_plain_primary"]

_BLOCK = 2880
_CHUNK = 1 << 20  # bytes of a gzip stream read at a time
_PIECE = 1 << 18  # bytes of pixels cast at a time: small enough to stay in the cache
_MAX_HEADER = 1000 * _BLOCK
_TYPES = {8: ">u1", 16: ">i2", 32: ">i4", 64: ">i8", -32: ">f4", -64: ">f8"}


def _header_end(buffer: bytes) -> int:
    """Bytes up to the end of the header block holding the END card, or -1."""
    for start in range(0, len(buffer) - 79, 80):
        if buffer[start : start + 8] == b"END     ":
            return -(-(start + 80) // _BLOCK) * _BLOCK
    return -1


def _parse(header, path: str):
    """Shape and dtype of a plain 2-D primary image, or None if it is not one.

    Raises
    ------
    InputError
        When a card cannot be parsed, an axis length is missing, or the image declared
        is larger than `MAX_IMAGE_BYTES`.
    """
    check_cards(header, path)
    check_declared_size(header, path)
    if header.get("NAXIS") != 2 or header.get("BSCALE", 1.0) != 1.0:
        return None
    dtype = _TYPES.get(header.get("BITPIX"))
    if dtype is None or header.get("GROUPS", False):
        return None
    return (header["NAXIS2"], header["NAXIS1"]), np.dtype(dtype)


def _truncated(path: str, shape, needed: int, available: int) -> InputError:
    msg = (
        f"{path} is truncated: its header declares a {shape[1]}×{shape[0]} image "
        f"({needed} bytes with the header) but the file has {available} bytes"
    )
    return InputError(msg)


def _fill(stream, shape: tuple[int, int], stored: np.dtype) -> tuple[np.ndarray, int]:
    """A native-order image of ``shape`` read from ``stream``'s ``stored`` (big-endian)
    values, and the bytes the stream gave (fewer than the image's when it ended early)."""
    data = np.empty(shape, dtype=stored.newbyteorder("="))
    flat = data.reshape(-1)
    if stored.isnative:  # bytes: no order to change
        return data, stream.read_into(memoryview(flat.view(np.uint8)))
    size = stored.itemsize
    piece = bytearray(_PIECE - _PIECE % size)
    view = memoryview(piece)
    done = 0
    while done < flat.size:
        count = min(len(piece) // size, flat.size - done)
        got = stream.read_into(view[: count * size])
        flat[done : done + got // size] = np.frombuffer(piece, dtype=stored, count=got // size)
        if got < count * size:
            return data, done * size + got
        done += count
    return data, data.nbytes


class _File:
    """A plain file read from where its pixels start, never more than asked for."""

    def __init__(self, handle) -> None:
        self._handle = handle

    def read_into(self, target: memoryview) -> int:
        """Fill ``target`` from the file; return the bytes written (fewer at its end)."""
        filled = 0
        while filled < len(target):
            got = self._handle.readinto(target[filled:])
            if not got:
                break
            filled += got
        return filled


def read_plain_primary(path: str):
    """Return ``(data, header)`` for a plain (or gzip) 2-D primary image, or None.

    Raises
    ------
    InputError
        When the header cannot be used (see `_parse`) or the file is truncated.
    """
    with open(path, "rb") as handle:
        start = handle.read(6)
        if start[:2] == b"\x1f\x8b":
            handle.seek(0)
            return _read_gzip(path, _Inflater(handle))
        if start != b"SIMPLE":
            return None
        handle.seek(0)
        try:
            header = fits.Header.fromfile(handle)
        except Exception:
            return None
        offset = -(-handle.tell() // _BLOCK) * _BLOCK
        layout = _parse(header, path)
        if layout is None:
            return None
        shape, dtype = layout
        needed = offset + shape[0] * shape[1] * dtype.itemsize
        available = os.fstat(handle.fileno()).st_size
        if available < needed:
            raise _truncated(path, shape, needed, available)
        handle.seek(offset)
        data, filled = _fill(_File(handle), shape, dtype)
    if offset + filled < needed:  # the file shrank while it was read
        raise _truncated(path, shape, needed, offset + filled)
    return data, header


class _Inflater:
    """A gzip stream inflated on demand, never more than asked for."""

    def __init__(self, handle) -> None:
        self._handle = handle
        self._inflater = zlib.decompressobj(31)
        self._pending = b""

    def read_into(self, target: memoryview) -> int:
        """Fill ``target`` from the stream; return the bytes written (fewer at its end)."""
        filled = 0
        while filled < len(target) and not self._inflater.eof:
            if not self._pending:
                self._pending = self._handle.read(_CHUNK)
                if not self._pending:
                    break
            piece = self._inflater.decompress(self._pending, min(_CHUNK, len(target) - filled))
            self._pending = self._inflater.unconsumed_tail
            target[filled : filled + len(piece)] = piece
            filled += len(piece)
        return filled


def _read_gzip_header(path: str, stream: _Inflater):
    """The header of a gzip FITS file and its length in bytes, or None."""
    buffer = bytearray()
    while len(buffer) < _MAX_HEADER:
        block = bytearray(_BLOCK)
        if stream.read_into(memoryview(block)) < _BLOCK:
            return None
        buffer += block
        if len(buffer) == _BLOCK and buffer[:6] != b"SIMPLE":
            return None
        end = _header_end(buffer[-_BLOCK:])
        if end >= 0:
            try:
                return fits.Header.fromstring(buffer.decode("ascii", "replace")), len(buffer)
            except Exception:
                return None
    return None


def _read_gzip(path: str, stream: _Inflater):
    """The pixels of a gzip file, inflated only after its header says how many there are."""
    try:
        found = _read_gzip_header(path, stream)
        if found is None:
            return None
        header, offset = found
        layout = _parse(header, path)
        if layout is None:
            return None
        shape, dtype = layout
        data, filled = _fill(stream, shape, dtype)
    except zlib.error:
        return None  # a damaged stream: astropy will say what is wrong
    if filled < data.nbytes:
        raise _truncated(path, shape, offset + data.nbytes, offset + filled)
    return data, header
