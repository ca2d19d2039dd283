"""The sky of a frame: a smooth surface and the noise about it, from a subsample.

A quadratic surface in x and y is fitted, with stars clipped, to a regular grid
of a few thousand pixels. Gradients from the Moon, twilight or vignetting are
then neither mistaken for noise nor left in the projections. Each term of the
surface is a product of a function of x and one of y, so its sums over any rows
or columns are cheap.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from donutguide.measure.statistics import median, robust_spread

__all__ = ["Sky", "fit_sky"]

_SAMPLES = 1 << 10
_MIN_FOR_SURFACE = 64
_CLIP = 3.0
_ROUNDS = 3
_SMALL = 1 << 16  # multiplications in one product made by one thread
# powers of (x, y) in each term of the surface
_POWERS = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2))
# for each axis summed over, the power of the coordinate across it in each term
_ACROSS = tuple(np.array([powers[1 - axis] for powers in _POWERS], dtype=float) for axis in (0, 1))


def _in_small_products(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """``left @ right`` ((n, a, k) by (n, k, b)) as a stack of products of a few rows each.

    A whole frame's surface as one product is shared out among threads, which wait
    on each other where the processor is busy with other programs (4-5 times the
    time); a stack of small products is made by one.
    """
    n, rows, inner = left.shape
    step = max(1, _SMALL // (inner * right.shape[2]))
    if rows <= step:
        return left @ right
    blocks = -(-rows // step)
    padded = np.zeros((n, blocks * step, inner), dtype=left.dtype)
    padded[:, :rows] = left
    out = padded.reshape(n, blocks, step, inner) @ right[:, None]
    return out.reshape(n, blocks * step, right.shape[2])[:, :rows]


def _scaled(index: np.ndarray, length: int) -> np.ndarray:
    half = max(length - 1, 1) / 2.0
    return (index - half) / half


@dataclass(frozen=True)
class Sky:
    """A smooth sky surface, its median level and the pixel noise about it."""

    shape: tuple[int, int]
    coefficients: np.ndarray
    level: float
    noise: float

    def at(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """The surface at pixels ``(rows, cols)``."""
        u = _scaled(np.asarray(cols, dtype=float), self.shape[1])
        v = _scaled(np.asarray(rows, dtype=float), self.shape[0])
        powers_u, powers_v = (1.0, u, u * u), (1.0, v, v * v)  # the powers in _POWERS
        return sum(
            c * powers_u[a] * powers_v[b]
            for c, (a, b) in zip(self.coefficients, _POWERS, strict=False)
        ) + np.zeros_like(u)

    def on_grids(self, rows: np.ndarray, cols: np.ndarray, along=None, dtype=float) -> np.ndarray:
        """The surface on grids: ``rows`` (n, a) by ``cols`` (n, b) gives (n, a, b).

        Each term is a power of x times a power of y, so the surface on a grid is
        a product of two small matrices: far cheaper than `at` on every pixel.
        ``along``: values (n, a) and (n, b) to add along each row and each column
        of the grids, in the same products. ``dtype``: of those products.
        """
        u = _scaled(np.asarray(cols, dtype=float), self.shape[1])
        v = _scaled(np.asarray(rows, dtype=float), self.shape[0])
        terms = np.zeros((5, 5))  # terms[power of y, power of x]; then the extra rows, columns
        for c, (a, b) in zip(self.coefficients, _POWERS, strict=False):
            terms[b, a] = c
        terms[3, 3] = terms[4, 4] = 1.0
        ones_u, ones_v = np.ones_like(u), np.ones_like(v)
        by_row, by_col = (np.zeros_like(v), np.zeros_like(u)) if along is None else along
        powers_u = np.stack((ones_u, u, u * u, ones_u, by_col), axis=-1)
        powers_v = np.stack((ones_v, v, v * v, by_row, ones_v), axis=-1)
        left = (powers_v @ terms).astype(dtype, copy=False)
        return _in_small_products(left, np.swapaxes(powers_u, -1, -2).astype(dtype, copy=False))

    def sums(self, axis: int, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Sums of the surface over rows ``start:stop`` (axis 0) or columns (axis 1).

        Returns one value per column (axis 0) or per row (axis 1).
        """
        across = self.shape[axis]
        stop = across if stop is None else stop
        return self._sums(axis, _strip_weights(across, axis, start, stop - start, 1))[0]

    def line_sums(self, axis: int, lines: np.ndarray) -> np.ndarray:
        """The surface along each of the rows (axis 0) or columns (axis 1) ``lines``."""
        inner = _scaled(np.asarray(lines, dtype=float), self.shape[axis])
        return self._sums(axis, inner[:, None] ** _ACROSS[axis])

    def group_sums(self, axis: int, groups: np.ndarray) -> np.ndarray:
        """Sums of the surface over each row of ``groups`` (lines across ``axis``)."""
        return self._sums(axis, _weights(groups, self.shape[axis], axis))

    def weighted_line_sums(self, axis: int, lines: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``weights @ line_sums(axis, lines)``, without making each line."""
        inner = _scaled(np.asarray(lines, dtype=float), self.shape[axis])
        terms = self.coefficients.size
        along = self.shape[1 - axis]
        per_term = weights @ inner[:, None] ** _ACROSS[axis][:terms]
        return (per_term * self.coefficients) @ _outer_powers(along, axis, terms)

    def strip_sums(self, axis: int, strip: int, n_strips: int) -> np.ndarray:
        """Sums of the surface over consecutive strips of ``strip`` rows (or columns)."""
        return self._sums(axis, _strip_weights(self.shape[axis], axis, 0, strip, n_strips))

    def _sums(self, axis: int, weights: np.ndarray) -> np.ndarray:
        """Sums of the surface per position along ``axis``, from `_weights` across it."""
        terms = self.coefficients.size
        along = self.shape[1 - axis]
        return (weights[:, :terms] * self.coefficients) @ _outer_powers(along, axis, terms)


def _weights(groups: np.ndarray, across: int, axis: int) -> np.ndarray:
    """Sum over each row of ``groups`` (indices across ``axis``) of each term's power there.

    Shape (len(groups), number of terms): the part of each term of the surface
    that does not vary along the projection.
    """
    inner = _scaled(groups.astype(float), across)
    return np.stack([np.sum(inner ** powers[1 - axis], axis=1) for powers in _POWERS], axis=1)


@lru_cache(maxsize=64)
def _strip_weights(across: int, axis: int, start: int, strip: int, n_strips: int) -> np.ndarray:
    """`_weights` of consecutive strips of ``strip`` lines from ``start``.

    They do not depend on the frame, only on its shape: they are kept.
    """
    groups = np.arange(start, start + n_strips * strip).reshape(n_strips, strip)
    weights = _weights(groups, across, axis)
    weights.flags.writeable = False
    return weights


@lru_cache(maxsize=16)
def _outer_powers(along: int, axis: int, terms: int) -> np.ndarray:
    """Powers of the scaled coordinate along the projection, one row per term."""
    outer = _scaled(np.arange(along, dtype=float), along)
    powers = np.stack([outer ** _POWERS[t][axis] for t in range(terms)])
    powers.flags.writeable = False
    return powers


@lru_cache(maxsize=8)
def _samples(shape: tuple[int, int]):
    """The step of the regular grid of pixels the sky is fitted to, and its design matrix.

    The design has one row per grid pixel (C order) and one column per term of
    the surface. Both are the same for every frame of a shape, so are kept.
    """
    height, width = shape
    step = max(1, int(np.sqrt(height * width / _SAMPLES)))
    rows, cols = np.mgrid[0:height:step, 0:width:step]
    u, v = _scaled(cols.ravel().astype(float), width), _scaled(rows.ravel().astype(float), height)
    design = np.stack([u**a * v**b for a, b in _POWERS], axis=1)
    design.flags.writeable = False
    return step, design


def _least_squares(design: np.ndarray, values: np.ndarray, keep=None) -> np.ndarray:
    """Least-squares coefficients, from the normal equations, of the rows ``keep`` (all).

    ``np.linalg.lstsq`` on the tall design costs three times as much and
    starts OpenBLAS threads; the design of a few smooth terms on [-1, 1] is
    well conditioned, and ``lstsq`` on the small normal equations still gives
    the minimum-norm answer when it is degenerate (a frame a few rows high).
    The rows left out are weighted by zero rather than copied out.
    """
    weighted = design.T if keep is None else design.T * keep
    coefficients, *_ = np.linalg.lstsq(weighted @ design, weighted @ values, rcond=None)
    return coefficients


def fit_sky(image: np.ndarray) -> Sky:
    """Fit the sky surface of ``image`` (NaN pixels ignored)."""
    step, design = _samples(image.shape)
    values = np.asarray(image[::step, ::step], dtype=np.float64).ravel()
    if image.dtype.kind == "f":
        finite = np.isfinite(values)
        if not finite.all():
            values, design = values[finite], design[finite]
    if values.size == 0:
        return Sky(image.shape, np.array([np.nan]), float("nan"), float("nan"))
    level = median(values)
    terms = len(_POWERS) if values.size >= _MIN_FOR_SURFACE else 1
    design = design[:, :terms]
    keep = None  # every sample, then those within the clip
    for _ in range(_ROUNDS):  # at least one: sets coefficients and spread
        coefficients = _least_squares(design, values, keep)
        residual = values - design @ coefficients
        spread = robust_spread(residual if keep is None else residual[keep])
        if spread == 0.0:
            break
        keep = np.abs(residual) < _CLIP * spread
        if np.count_nonzero(keep) < terms * 4:
            break
    if spread == 0.0:  # a noise-free or flat image: the quantum of its values
        spread = 0.3 if image.dtype.kind in "uib" else 1e-9 * max(1.0, abs(level))
    return Sky(image.shape, coefficients, level, spread)
