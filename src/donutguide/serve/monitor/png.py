"""A small PNG encoder for the monitor's frame thumbnail (8-bit grey, zlib)."""

from __future__ import annotations

import struct
import zlib

import numpy as np

from donutguide.errors import InputError

__all__ = ["encode_png", "stretch"]

_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _chunk(kind: bytes, payload: bytes) -> bytes:
    body = kind + payload
    return struct.pack(">I", len(payload)) + body + struct.pack(">I", zlib.crc32(body))


def encode_png(image: np.ndarray) -> bytes:
    """The bytes of a PNG file holding ``image`` (2-D, uint8) as 8-bit greyscale.

    Parameters
    ----------
    image : ndarray of uint8, shape (height, width)

    Returns
    -------
    bytes
        A complete PNG file (one IDAT chunk, no filtering).
    """
    image = np.asarray(image)
    if image.ndim != 2 or image.dtype != np.uint8 or 0 in image.shape:
        msg = (
            f"a PNG thumbnail needs a non-empty 2-D uint8 image; received an array of "
            f"shape {image.shape} and dtype {image.dtype}"
        )
        raise InputError(msg)
    height, width = image.shape
    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)  # 8-bit grey
    rows = np.zeros((height, width + 1), dtype=np.uint8)  # each row: filter 0, then pixels
    rows[:, 1:] = image
    return (
        _SIGNATURE
        + _chunk(b"IHDR", header)
        + _chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
        + _chunk(b"IEND", b"")
    )


def stretch(image: np.ndarray, low: float = 30.0, high: float = 99.9) -> np.ndarray:
    """A display stretch: the ``low``–``high`` percentiles mapped to 0–255 on a square root.

    In a star field most pixels are sky, so the 30th percentile sits just under
    it: the sky shows dark grey, and the square root lifts the faint stars
    without burning out the bright ones. A flat image comes back mid-grey.
    """
    values = np.asarray(image, dtype=float)
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return np.zeros(values.shape, dtype=np.uint8)
    lo, hi = np.percentile(finite, [low, high])
    if hi <= lo:
        return np.full(values.shape, 128, dtype=np.uint8)
    scaled = np.clip((np.nan_to_num(values, nan=lo) - lo) / (hi - lo), 0.0, 1.0)
    return np.round(255.0 * np.sqrt(scaled)).astype(np.uint8)
