"""One pass over the pixels: strip sums, block sums and bright-pixel candidates.

Everything the measurement needs from a full frame is gathered here, in a single
read of the pixels (strip by strip, split over two threads for large frames): column sums in
horizontal strips, row sums in vertical blocks, and the flat indices of pixels
above a threshold. Later steps work on these small arrays only.
"""

from __future__ import annotations

import itertools
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = ["PixelSums", "accumulator", "pixel_sums"]

_THREADED_PIXELS = 1 << 20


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
        Flat (C-order) indices of pixels above the threshold.
    """

    strips: np.ndarray
    blocks: np.ndarray
    strip_height: int
    block_width: int
    columns: np.ndarray
    rows: np.ndarray
    candidates: np.ndarray


def accumulator(dtype: np.dtype) -> np.dtype:
    """Return the cheapest exact dtype for sums of up to 32768 pixels."""
    dtype = np.dtype(dtype)
    if dtype.kind == "f":
        return np.dtype(np.float64) if dtype.itemsize > 4 else np.dtype(np.float32)
    if dtype.kind in "ub" and dtype.itemsize <= 2:
        return np.dtype(np.uint32)
    if dtype.kind == "i" and dtype.itemsize <= 2:
        return np.dtype(np.int32)
    return np.dtype(np.int64)


def _split(length: int, parts: int) -> int:
    """Return ``length // parts`` with at least 1 and at most 32768."""
    return int(min(32768, max(1, length // parts)))


def _threshold_in(dtype: np.dtype, threshold: float):
    """Return ``threshold`` in ``dtype`` so the comparison needs no cast."""
    if dtype.kind == "f":
        return dtype.type(threshold)
    info = np.iinfo(dtype)
    return dtype.type(int(np.clip(np.floor(threshold), info.min, info.max)))


def _part(image, row0, row1, strip_height, block_width, n_blocks, threshold, acc):
    """Sums and candidates of the rows ``row0:row1`` (a whole number of strips).

    Strip by strip, so that each strip is read from memory once and its three
    uses (column sums, block sums, bright pixels) find it in the cache.
    """
    width = image.shape[1]
    n_strips = (row1 - row0) // strip_height
    strips = np.empty((n_strips, width), dtype=acc)
    blocks, candidates = [], []
    edges = [row0 + k * strip_height for k in range(n_strips + 1)]
    if edges[-1] < row1:
        edges.append(row1)  # the rows left over: in the blocks, not in a strip
    rest_rows = np.zeros(width)
    for k, (start, stop) in enumerate(itertools.pairwise(edges)):
        chunk = image[start:stop]
        if k < n_strips:
            strips[k] = chunk.sum(axis=0, dtype=acc)
        else:
            rest_rows = chunk.sum(axis=0, dtype=np.float64)
        cut = chunk[:, : n_blocks * block_width].reshape(stop - start, n_blocks, block_width)
        blocks.append(cut.sum(axis=2, dtype=acc))
        if threshold is not None:
            candidates.append(np.flatnonzero(chunk > threshold) + start * width)
    blocks = np.concatenate(blocks)
    rest_cols = image[row0:row1, n_blocks * block_width :].sum(axis=1, dtype=np.float64)
    candidates = np.concatenate(candidates) if candidates else np.empty(0, dtype=np.int64)
    return strips, rest_rows, blocks, rest_cols, candidates


@lru_cache(maxsize=1)
def _pool() -> ThreadPoolExecutor:
    return ThreadPoolExecutor(max_workers=2, thread_name_prefix="donutguide-sums")


# a forked process has the pool object but not its threads: it must make its own
os.register_at_fork(after_in_child=_pool.cache_clear)


def pixel_sums(
    image: np.ndarray, *, n_strips: int, n_blocks: int, threshold: float | None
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
    """
    height, width = image.shape
    strip_height = _split(height, n_strips)
    block_width = _split(width, n_blocks)
    n_strips = height // strip_height
    n_blocks = width // block_width
    acc = accumulator(image.dtype)
    if threshold is not None:
        threshold = _threshold_in(image.dtype, threshold)
    args = (strip_height, block_width, n_blocks, threshold, acc)
    if image.size >= _THREADED_PIXELS and n_strips >= 2:
        middle = (n_strips // 2) * strip_height
        halves = [(0, middle), (middle, height)]
        parts = list(_pool().map(lambda span: _part(image, *span, *args), halves))
    else:
        parts = [_part(image, 0, height, *args)]
    strips = np.concatenate([p[0] for p in parts]).astype(np.float64)
    rest_rows = sum(p[1] for p in parts)
    blocks = np.concatenate([p[2] for p in parts]).astype(np.float64)
    rest_cols = np.concatenate([p[3] for p in parts])
    columns = strips.sum(axis=0) + rest_rows
    rows = blocks.sum(axis=1) + rest_cols
    candidates = np.concatenate([p[4] for p in parts])
    return PixelSums(strips, blocks, strip_height, block_width, columns, rows, candidates)
