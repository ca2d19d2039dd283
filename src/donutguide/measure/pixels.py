"""The 2-D refinement: the shift from the pixels near stars, at the photon limit.

The projections find the shift to a fraction of a pixel; the pixels hold several
times more information than the projections (eight times more in a sky-limited
field). The reference is cut into tiles and only those that carry starlight are
kept (`donutguide.measure.tiles`). Both frames are smoothed by a Gaussian of 1.5 to
2 px (broader for broad stars: noise in the slopes of faint broad stars would
otherwise bias the fit); the reference's smoothed tiles and their exact slopes are
made once. For each frame, its tiles are moved back by the current shift and a
Gauss–Newton (Lucas–Kanade) step fits the residual shift, the frame's transmission
and a sky offset in each tile. Two or three steps converge.

The uncertainty comes from the scatter of the tiles' contributions to the fit (a
cluster-robust sandwich), so it holds whatever the noise's correlation within a
tile and grows when the model misfits (a field that turned, another field).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from donutguide.measure.projections import Projections
from donutguide.measure.robust import MAD_TO_SIGMA
from donutguide.measure.tiles import (
    TILE,
    Patches,
    bad_pixels,
    clean_block,
    clean_patches,
    find_tiles,
    margin,
    moved,
    rms_width,
    saturation,
    smoothed_gradient,
)

__all__ = ["PixelMatch", "PixelReference"]

_MAX_SMOOTHING = 2.0  # px: Gaussian sigma of the smoothing of broad stars, at most
_SMOOTHING_PER_WIDTH = 0.5  # smoothing sigma per unit of the stars' rms width
_MIN_SMOOTHING = 1.5  # px: and at least (below, sampling the kernel would alias)
_MIN_BIN = 4
_STEPS = 6
_CONVERGED = 1e-3  # px: a step this small ends the fit (the next would be ~1e-4 of it)
_FEW_TILES = 12  # with fewer, the scatter of the tiles is not trusted alone
_OUTLIER_SIGMAS = 8.0  # a tile's score this far out of the others' spread is left out


@dataclass(frozen=True)
class PixelMatch:
    """The refined shift and what it rests on.

    Attributes
    ----------
    x, y : float
        Star motion (pixels).
    sigma_x, sigma_y : float
        One-sigma uncertainty (pixels).
    amplitude : float
        Frame starlight over the reference's in the tiles.
    tiles : int
        Tiles used.
    converged : bool
        Whether the fit converged within the allowed steps.
    """

    x: float
    y: float
    sigma_x: float
    sigma_y: float
    amplitude: float
    tiles: int
    converged: bool


@dataclass(frozen=True)
class _Model:
    """The reference's side of the fit, per tile: model columns and normal matrices."""

    columns: np.ndarray  # (3, n, tile, tile): -slope x, -slope y, smoothed reference
    normals: np.ndarray  # (n, 3, 3)


class PixelReference:
    """The reference's tiles that carry starlight, ready to refine shifts on.

    Parameters
    ----------
    reference : Projections
        The reference's projections: its pixels, sky, fixed pattern and defects.
    """

    def __init__(self, reference: Projections):
        self.shape = reference.pixels.shape
        noise = float(reference.sky.noise)
        self.tile = tile = min(TILE, (min(self.shape) // _MIN_BIN) * _MIN_BIN)
        self.smoothing = _MIN_SMOOTHING
        self.patches = Patches(np.empty(0, int), np.empty(0, int), tile)
        self._model: _Model | None = None
        if tile < _MIN_BIN or not noise > 0:
            return
        clean = clean_block(reference, slice(0, self.shape[0]), slice(0, self.shape[1]))
        rows, cols = find_tiles(clean, noise, tile)
        if rows.size == 0:
            return
        width = rms_width(Patches(rows * tile, cols * tile, tile).of(clean), noise)
        self.smoothing = float(
            np.clip(_SMOOTHING_PER_WIDTH * width, _MIN_SMOOTHING, _MAX_SMOOTHING)
        )
        edge = margin(self.smoothing)
        tops = Patches(rows * tile, cols * tile, tile).of(clean).max(axis=(1, 2))
        inside = tops < saturation(reference)
        inside &= (rows * tile >= edge) & (cols * tile >= edge)
        inside &= rows * tile + tile + edge <= self.shape[0]
        inside &= cols * tile + tile + edge <= self.shape[1]
        self.patches = Patches(
            rows[inside] * tile - edge, cols[inside] * tile - edge, tile + 2 * edge
        )
        if not inside.any():
            return
        self._model = self._fit_model(self.patches.of(clean), bad_pixels(reference))

    def _fit_model(self, patches: np.ndarray, bad: np.ndarray | None) -> _Model:
        """Smoothed reference tiles, their slopes, less each tile's mean; normal matrices."""
        base = moved(patches, 0.0, 0.0, self.smoothing)
        gx, gy = smoothed_gradient(patches, self.smoothing)
        columns = np.stack((-gx, -gy, base))
        columns -= columns.mean(axis=(2, 3), keepdims=True)  # a sky offset in each tile
        if bad is not None:
            edge = margin(self.smoothing)
            inner = self.patches.of(bad)[:, edge:-edge, edge:-edge]
            columns *= ~inner
        normals = np.einsum("atij,btij->tab", columns, columns)
        return _Model(columns, normals)

    def refine(self, frame: Projections, start) -> PixelMatch | None:
        """Refine ``start`` (x, y) on the pixels of ``frame``; None where it cannot.

        Tiles whose contribution stands far out of the others' (a saturated or
        variable star, a satellite trail, a star that is not in the reference)
        are left out and the fit is made again without them.
        """
        x, y = float(start[0]), float(start[1])
        if self._model is None or not (np.isfinite(x) and np.isfinite(y)):
            return None
        dx, dy = int(np.rint(x)), int(np.rint(y))
        keep = self._inside(dx, dy)
        if not keep.any():
            return None
        patches = self.patches.subset(keep)
        seen = clean_patches(frame, patches, dy, dx)
        columns = self._model.columns[:, keep]
        normals = self._model.normals[keep]
        used = self._frame_weight(frame, patches, dx, dy)
        if used is not None:
            masked = columns * ~used
            normals = normals - np.einsum("atij,btij->tab", masked, masked)
            columns = columns * used
        active = seen.max(axis=(1, 2)) < saturation(frame)
        fit = _Fit(seen, columns, normals, self.smoothing)
        state = fit.run(active, np.array([x - dx, y - dy]), 1.0)
        if state is not None:
            outliers = _outliers(state.scores, normals, active)
            if outliers.any():
                state = fit.run(active & ~outliers, state.fraction, state.amplitude)
        if state is None:
            return None
        sigma = state.sigma(normals, used)
        return PixelMatch(
            dx + float(state.fraction[0]),
            dy + float(state.fraction[1]),
            float(sigma[0]),
            float(sigma[1]),
            float(state.amplitude),
            int(state.active.sum()),
            state.converged,
        )

    def _inside(self, dx: int, dy: int) -> np.ndarray:
        """Which patches, moved by (dx, dy), lie inside the frame."""
        p = self.patches
        height, width = self.shape
        keep = (p.rows + dy >= 0) & (p.cols + dx >= 0)
        keep &= (p.rows + dy + p.size <= height) & (p.cols + dx + p.size <= width)
        return keep

    def _frame_weight(self, frame: Projections, patches: Patches, dx: int, dy: int):
        """False at the frame's pixels near its defects, NaN or masked pixels (None: none)."""
        bad = bad_pixels(frame)
        if bad is None:
            return None
        edge = margin(self.smoothing)
        inner = patches.of(bad, dy, dx)[:, edge:-edge, edge:-edge]
        return None if not inner.any() else ~inner


@dataclass(frozen=True)
class _State:
    """Where a fit ended: the shift's sub-pixel part, the amplitude, the tiles' scores."""

    fraction: np.ndarray
    amplitude: float
    scores: np.ndarray  # (tiles, 3)
    residual: np.ndarray  # (tiles, tile, tile)
    active: np.ndarray
    converged: bool

    def sigma(self, normals: np.ndarray, used: np.ndarray | None) -> np.ndarray:
        """One-sigma errors of the shift (x, y), in pixels."""
        active = self.active
        residual = self.residual[active]
        if used is not None:
            residual = np.where(used[active], residual, np.nan)
        spread = _sandwich(normals[active].sum(axis=0), self.scores[active], residual)
        return spread / abs(self.amplitude)


@dataclass(frozen=True)
class _Fit:
    """Gauss–Newton steps of one frame's tiles against the reference's model."""

    seen: np.ndarray  # the frame's cleaned patches
    columns: np.ndarray
    normals: np.ndarray
    smoothing: float

    def run(self, active: np.ndarray, fraction: np.ndarray, amplitude: float) -> _State | None:
        """Steps from ``fraction`` and ``amplitude`` on the ``active`` tiles (None: fails)."""
        if not active.any():
            return None
        normal = self.normals[active].sum(axis=0)
        converged = False
        for _ in range(_STEPS):
            residual = moved(self.seen, -fraction[0], -fraction[1], self.smoothing)
            # the reference's columns are without their tile means: so, in effect, is this
            residual -= amplitude * self.columns[2]
            scores = np.einsum("atij,tij->ta", self.columns, residual)
            try:
                step = np.linalg.solve(normal, scores[active].sum(axis=0))
            except np.linalg.LinAlgError:
                return None
            if not (np.all(np.isfinite(step)) and amplitude > 0):
                return None
            fraction = fraction + step[:2] / amplitude
            amplitude += step[2]
            if np.max(np.abs(fraction)) > 1.0 or not amplitude > 0:
                return None
            if np.max(np.abs(step[:2] / amplitude)) < _CONVERGED:
                converged = True
                break
        return _State(fraction, float(amplitude), scores, residual, active, converged)


def _outliers(scores: np.ndarray, normals: np.ndarray, active: np.ndarray) -> np.ndarray:
    """Active tiles whose scores, in units of their own spread, stand far out of the rest."""
    scale = np.sqrt(np.maximum(np.diagonal(normals, axis1=1, axis2=2), 1e-300))
    z = np.abs(scores / scale)
    spread = MAD_TO_SIGMA * np.median(z[active], axis=0)
    return active & np.any(z > _OUTLIER_SIGMAS * np.maximum(spread, 1e-300), axis=1)


def _sandwich(normal: np.ndarray, scores: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """One-sigma errors of the fitted (amplitude-scaled) shift, from the tiles' scores.

    The scores of the tiles scatter by the noise of their pixels, whatever its
    correlation within a tile (the smoothing correlates it), and by any misfit the
    model leaves (a turn, a change of scale). With few tiles that scatter is poorly
    known, and the error is not taken below what the residuals' spread gives.
    """
    n = scores.shape[0]
    inverse = np.linalg.inv(normal)
    centred = scores - scores.mean(axis=0)
    meat = centred.T @ centred * (n / max(n - 3, 1))
    variance = np.diag(inverse @ meat @ inverse)[:2]
    if n < _FEW_TILES:
        residual = residual - np.nanmean(residual, axis=(1, 2), keepdims=True)
        variance = np.maximum(variance, np.diag(inverse)[:2] * float(np.nanmean(residual**2)))
    return np.sqrt(np.maximum(variance, 0.0))
