"""One pass over the pixels: strip sums, block sums and bright-pixel candidates.

Everything the measurement needs from a full frame is gathered here: column sums
in horizontal strips, row sums in vertical blocks, and the flat indices of pixels
above a threshold. Later steps work on these small arrays only.

The sums are made strip by strip, so that each strip is read from memory once
and its uses find it in the cache. For large frames the bright pixels are found
meanwhile, band by band, by a second thread, in a few numpy calls per band: the
two threads then seldom wait for each other to take the GIL back. (Splitting
the strips between two threads, each making hundreds of small calls, gained
nothing on a 2-core machine: most of the time went in handing the GIL over.)
"""

from __future__ import annotations

import itertools
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = ["PixelSums", "accumulator", "pixel_sums"]

_THREADED_PIXELS = 1 << 20
_BAND_PIXELS = 1 << 20  # bright pixels are searched in bands of about this many pixels
_AT_ONCE_PIXELS = 1 << 18  # frames up to this size fit the cache: summed in a few calls


@dataclass(frozen=True)
class PixelSums:
    """Sums of one frame gathered in one pass.

    Attributes
    ----------
    strips : ndarray, shape (n_strips, width)
        Column sums of each full horizontal strip of ``strip_height`` rows.
    blocks : ndarray, shape (height, n_blocks)
        Row sums of each full vertical block of ``block_width`` columns.
    columns, rows : ndarray
        Column sums and row sums over the whole frame (float64).
    candidates : ndarray of int64
        Flat (C-order) indices of pixels above the threshold (those the screen
        kept, if one was given).
    brightest : (float, int) or None
        The highest pixel value above the threshold and how many pixels have it
        (the threshold and 0 when no pixel is above it; None without a threshold).
    """

    strips: np.ndarray
    blocks: np.ndarray
    strip_height: int
    block_width: int
    columns: np.ndarray
    rows: np.ndarray
    candidates: np.ndarray
    brightest: tuple[float, int] | None = None


def accumulator(dtype: np.dtype) -> np.dtype:
    """Return the cheapest exact dtype for sums of up to 32768 pixels (float64 for 64-bit ones)."""
    dtype = np.dtype(dtype)
    if dtype.kind == "f":
        return np.dtype(np.float64) if dtype.itemsize > 4 else np.dtype(np.float32)
    if dtype.kind in "ub" and dtype.itemsize <= 2:
        return np.dtype(np.uint32)
    if dtype.kind == "i" and dtype.itemsize <= 2:
        return np.dtype(np.int32)
    if dtype.itemsize > 4:  # 64-bit pixels at full range would wrap round an int64 sum
        return np.dtype(np.float64)
    return np.dtype(np.int64)


def _split(length: int, parts: int) -> int:
    """Return ``length // parts`` with at least 1 and at most 32768."""
    return int(min(32768, max(1, length // parts)))


def _threshold_in(dtype: np.dtype, threshold: float):
    """Return ``threshold`` in ``dtype`` so the comparison needs no cast."""
    if dtype.kind == "f":
        return dtype.type(threshold)
    info = np.iinfo(dtype)
    if not threshold < float(info.max):  # float(info.max) of a 64-bit type rounds up
        return dtype.type(info.max)
    return dtype.type(max(int(np.floor(threshold)), info.min))


_FLOAT32_EXACT = 1 << 24  # integers up to this are exact in float32


def _float32_is_exact(dtype: np.dtype, length: int) -> bool:
    """Whether float32 sums of up to ``length`` pixels of ``dtype`` are exact.

    True for small integers (8 and 16 bits) while every partial sum stays
    within 2**24: each addition is then exact, whatever the order of summation.
    """
    if dtype.kind == "b":
        return length <= _FLOAT32_EXACT
    if dtype.kind not in "ui" or dtype.itemsize > 2:
        return False
    info = np.iinfo(dtype)
    return max(abs(int(info.min)), int(info.max)) * length <= _FLOAT32_EXACT


def _sums_float(chunk, buffer, n_blocks: int, block_width: int):
    """Column sums and block row sums of ``chunk`` from a float32 copy of it (float
    pixels as they are: ``buffer`` None).

    numpy's integer reductions cast in small buffers; on a float32 copy the
    column sums and (with ``np.einsum``) the block sums cost less than half as
    much, and with `_float32_is_exact` they are the same exact integers. On float
    pixels ``np.einsum`` sums the blocks in a third of the time ``sum(axis=2)`` takes.
    (BLAS products would be faster still, but OpenBLAS runs products of this size on
    every core, and its spinning threads then slow the rest of the measurement.)
    """
    rows = chunk.shape[0]
    values = chunk
    if buffer is not None:
        values = buffer[:rows]
        np.copyto(values, chunk)
    columns = np.add.reduce(values, axis=0)
    cut = values[:, : n_blocks * block_width].reshape(rows, n_blocks, block_width)
    return columns, np.einsum("rbc->rb", cut)


def _sums_exact(chunk, acc, n_blocks: int, block_width: int):
    """Column sums and block row sums of ``chunk`` with numpy, in ``acc``."""
    rows = chunk.shape[0]
    cut = chunk[:, : n_blocks * block_width].reshape(rows, n_blocks, block_width)
    return chunk.sum(axis=0, dtype=acc), cut.sum(axis=2, dtype=acc)


def _bright(image: np.ndarray, threshold) -> np.ndarray:
    """Flat (C-order) indices of the pixels of ``image`` above ``threshold``.

    Bright pixels are sparse, and ``np.flatnonzero`` of a whole boolean mask
    costs three times the comparison: the mask is first read as 8-byte words,
    and only the non-zero words are searched byte by byte.
    """
    size = image.size
    mask = np.empty(-(-size // 8) * 8, dtype=bool)
    mask[size:] = False
    np.greater(image, threshold, out=mask[:size].reshape(image.shape))
    words = np.flatnonzero(mask.view(np.uint64) != 0)
    found = np.flatnonzero(mask.reshape(-1, 8)[words])
    return words[found >> 3] * 8 + (found & 7)


class _BrightPixels:
    """The bright pixels of a frame, searched band by band by whichever thread is free.

    A second thread starts on the bands while the calling thread makes the
    sums, then the calling thread takes the bands left: on a quiet 2-core
    machine the second thread does most of them side by side with the sums;
    on a busy one, where it may not get a core soon, nothing waits for it.
    """

    def __init__(self, image: np.ndarray, threshold, n_bands: int, screen=None):
        edges = np.linspace(0, image.shape[0], n_bands + 1).astype(int)
        self._image = image
        self._threshold = threshold
        self._screen = screen
        self._bands = list(itertools.pairwise(edges.tolist()))
        self._found = [None] * len(self._bands)
        self._tops = [(float(threshold), 0)] * len(self._bands)
        self._taken = 0
        self._lock = threading.Lock()

    def _take(self) -> int | None:
        with self._lock:
            band, self._taken = self._taken, self._taken + 1
        return band if band < len(self._bands) else None

    def search(self) -> None:
        """Search the bands that no thread has taken yet."""
        while (band := self._take()) is not None:
            start, stop = self._bands[band]
            pixels = self._image[start:stop]
            found = _bright(pixels, self._threshold)
            if found.size:  # the brightest, while they are in the cache
                values = pixels[np.divmod(found, pixels.shape[1])]
                top = values.max()
                self._tops[band] = (float(top), int(np.count_nonzero(values == top)))
            found += start * self._image.shape[1]
            if self._screen is not None:
                found = found[self._screen(self._image, found)]
            self._found[band] = found

    def candidates(self) -> np.ndarray:
        """Flat indices of the bright pixels, once every band has been searched."""
        return np.concatenate(self._found)

    def brightest(self) -> tuple[float, int]:
        """The highest value of the bright pixels and how many have it (see `PixelSums`)."""
        top = max(value for value, _ in self._tops)
        return top, sum(count for value, count in self._tops if value == top)


def _sums_at_once(image, strip_height: int, block_width: int, n_blocks: int):
    """`_strip_sums` of a small frame from one float32 copy of it, in a few calls.

    A small frame stays in the cache, so strip by strip gains nothing, while the
    calls per strip are what a small frame costs; the sums are the same exact
    integers (see `_float32_is_exact`).
    """
    height, width = image.shape
    n_strips = height // strip_height
    values = image.astype(np.float32)
    full = values[: n_strips * strip_height].reshape(n_strips, strip_height, width)
    strips = np.einsum("shw->sw", full)
    rest_rows = values[n_strips * strip_height :].sum(axis=0, dtype=np.float64)
    cut = values[:, : n_blocks * block_width].reshape(height, n_blocks, block_width)
    rest_cols = values[:, n_blocks * block_width :].sum(axis=1, dtype=np.float64)
    return strips, rest_rows, np.einsum("rbc->rb", cut), rest_cols


def _strip_sums(image, strip_height: int, block_width: int, n_blocks: int, acc):
    """Column sums of each full strip, of the rows left over, and block row sums.

    Returns ``(strips, rest_rows, blocks, rest_cols)``: ``rest_rows`` are the
    column sums of the rows below the last full strip, ``rest_cols`` the row
    sums of the columns right of the last full block (both float64).
    """
    height, width = image.shape
    n_strips = height // strip_height
    fast = _float32_is_exact(image.dtype, max(strip_height, block_width))
    if fast and image.size <= _AT_ONCE_PIXELS:
        return _sums_at_once(image, strip_height, block_width, n_blocks)
    floats = image.dtype == acc  # float32 or float64: summed as they are
    strips = np.empty((n_strips, width), dtype=np.float32 if fast else acc)
    buffer = np.empty((strip_height, width), dtype=np.float32) if fast else None
    blocks = []
    edges = [k * strip_height for k in range(n_strips + 1)]
    if edges[-1] < height:
        edges.append(height)  # the rows left over: in the blocks, not in a strip
    rest_rows = np.zeros(width)
    for k, (start, stop) in enumerate(itertools.pairwise(edges)):
        chunk = image[start:stop]
        if fast or floats:
            columns, block_sums = _sums_float(chunk, buffer, n_blocks, block_width)
        else:
            columns, block_sums = _sums_exact(chunk, acc, n_blocks, block_width)
        if k < n_strips:
            strips[k] = columns
        elif fast:
            rest_rows = columns.astype(np.float64)
        else:
            rest_rows = chunk.sum(axis=0, dtype=np.float64)
        blocks.append(block_sums)
    rest_cols = image[:, n_blocks * block_width :].sum(axis=1, dtype=np.float64)
    return strips, rest_rows, np.concatenate(blocks), rest_cols


@lru_cache(maxsize=1)
def _pool() -> ThreadPoolExecutor:
    return ThreadPoolExecutor(max_workers=1, thread_name_prefix="donutguide-sums")


# a forked process has the pool object but not its thread: it must make its own
os.register_at_fork(after_in_child=_pool.cache_clear)


def pixel_sums(
    image: np.ndarray,
    *,
    n_strips: int,
    n_blocks: int,
    threshold: float | None,
    screen=None,
) -> PixelSums:
    """Gather strip sums, block sums and bright pixels of ``image`` in one pass.

    Parameters
    ----------
    image : ndarray, shape (height, width)
        The pixels (any real dtype; a strided view is fine, nothing is copied).
    n_strips, n_blocks : int
        How many horizontal strips and vertical blocks to sum separately.
    threshold : float or None
        Pixels above it are returned as candidates; None returns none.
    screen : callable or None
        ``screen(image, candidates)`` says which of some candidates (flat
        indices) to keep: a cheap check made band by band, by the thread that
        found them, while their pixels are in the cache.
    """
    height, width = image.shape
    strip_height = _split(height, n_strips)
    block_width = _split(width, n_blocks)
    n_blocks = width // block_width
    acc = accumulator(image.dtype)
    bright = helper = None
    if threshold is not None:
        n_bands = max(1, min(height, image.size // _BAND_PIXELS))
        bright = _BrightPixels(image, _threshold_in(image.dtype, threshold), n_bands, screen)
        if image.size >= _THREADED_PIXELS:
            helper = _pool().submit(bright.search)
    strips, rest_rows, blocks, rest_cols = _strip_sums(
        image, strip_height, block_width, n_blocks, acc
    )
    candidates, brightest = np.empty(0, dtype=np.int64), None
    if bright is not None:
        bright.search()
        if helper is not None:
            helper.result()  # the band it is on, and any error it met
        candidates, brightest = bright.candidates(), bright.brightest()
    strips = strips.astype(np.float64)
    blocks = blocks.astype(np.float64)
    columns = strips.sum(axis=0) + rest_rows
    rows = np.einsum("rb->r", blocks) + rest_cols  # sum(axis=1) is slow over 16 columns
    return PixelSums(
        strips, blocks, strip_height, block_width, columns, rows, candidates, brightest
    )
