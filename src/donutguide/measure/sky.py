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

__all__ = ["Sky", "fit_sky"]

_SAMPLES = 1 << 10
_MIN_FOR_SURFACE = 64
_CLIP = 3.0
_ROUNDS = 3
# powers of (x, y) in each term of the surface
_POWERS = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2))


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
        return sum(
            c * u**a * v**b for c, (a, b) in zip(self.coefficients, _POWERS, strict=False)
        ) + np.zeros_like(u)

    def sums(self, axis: int, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Sums of the surface over rows ``start:stop`` (axis 0) or columns (axis 1).

        Returns one value per column (axis 0) or per row (axis 1).
        """
        across = self.shape[axis]
        stop = across if stop is None else stop
        return self._sums(axis, np.arange(start, stop)[None, :])[0]

    def line_sums(self, axis: int, lines: np.ndarray) -> np.ndarray:
        """The surface along each of the rows (axis 0) or columns (axis 1) ``lines``."""
        return self._sums(axis, np.asarray(lines)[:, None])

    def strip_sums(self, axis: int, strip: int, n_strips: int) -> np.ndarray:
        """Sums of the surface over consecutive strips of ``strip`` rows (or columns)."""
        return self._sums(axis, np.arange(n_strips * strip).reshape(n_strips, strip))

    def _sums(self, axis: int, groups: np.ndarray) -> np.ndarray:
        """Sums over each row of ``groups`` (indices across ``axis``), per position along."""
        across, along = self.shape[axis], self.shape[1 - axis]
        inner = _scaled(groups.astype(float), across)
        terms = self.coefficients.size
        weights = np.stack(
            [np.sum(inner ** _POWERS[t][1 - axis], axis=1) for t in range(terms)], axis=1
        )
        return (weights * self.coefficients) @ _outer_powers(along, axis, terms)


@lru_cache(maxsize=16)
def _outer_powers(along: int, axis: int, terms: int) -> np.ndarray:
    """Powers of the scaled coordinate along the projection, one row per term."""
    outer = _scaled(np.arange(along, dtype=float), along)
    powers = np.stack([outer ** _POWERS[t][axis] for t in range(terms)])
    powers.flags.writeable = False
    return powers


def _robust_spread(values: np.ndarray) -> float:
    centre = np.median(values)
    return 1.4826 * float(np.median(np.abs(values - centre)))


def fit_sky(image: np.ndarray) -> Sky:
    """Fit the sky surface of ``image`` (NaN pixels ignored)."""
    height, width = image.shape
    step = max(1, int(np.sqrt(image.size / _SAMPLES)))
    rows, cols = np.mgrid[0:height:step, 0:width:step]
    values = np.asarray(image[::step, ::step], dtype=np.float64).ravel()
    rows, cols = rows.ravel(), cols.ravel()
    finite = np.isfinite(values)
    values, rows, cols = values[finite], rows[finite], cols[finite]
    if values.size == 0:
        return Sky(image.shape, np.array([np.nan]), float("nan"), float("nan"))
    level = float(np.median(values))
    terms = len(_POWERS) if values.size >= _MIN_FOR_SURFACE else 1
    u, v = _scaled(cols.astype(float), width), _scaled(rows.astype(float), height)
    design = np.stack([u**a * v**b for a, b in _POWERS[:terms]], axis=1)
    keep = np.ones(values.size, dtype=bool)
    coefficients = np.zeros(terms)
    coefficients[0] = level
    spread = _robust_spread(values)
    for _ in range(_ROUNDS):
        coefficients, *_ = np.linalg.lstsq(design[keep], values[keep], rcond=None)
        residual = values - design @ coefficients
        spread = _robust_spread(residual[keep])
        if spread == 0.0:
            break
        keep = np.abs(residual) < _CLIP * spread
        if keep.sum() < terms * 4:
            break
    if spread == 0.0:  # a noise-free or flat image: the quantum of its values
        spread = 0.3 if image.dtype.kind in "uib" else 1e-9 * max(1.0, abs(level))
    return Sky(image.shape, coefficients, level, spread)
