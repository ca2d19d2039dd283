"""Gauss–Newton steps of a frame's tiles against the reference's model of them.

The reference's side (`Model`): its smoothed tiles, their exact slopes, where they
lie, and the normal matrices of the eight parameters of the fit (a shift at the
frame centre, the frame's transmission, a 2x2 matrix about the centre, a change of
seeing), less what the reference's own noise adds to them. The frame's side
(`TileFit`): its tiles cut at the whole pixels nearest the current motion, moved
back by the rest, and the steps. Used by `donutguide.measure.pixels`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from donutguide.measure.projections import Projections
from donutguide.measure.tiles import (
    Patches,
    bad_patches,
    clean_patches,
    margin,
    moved_each,
    noise_gains,
    saturation,
)

if TYPE_CHECKING:
    from donutguide.measure.pixels import PixelReference

__all__ = [
    "FitState",
    "Model",
    "TileFit",
    "information",
    "model_columns",
    "noise_normals",
    "with_normals",
]

_STEPS = 30
# px: a step this small ends the fit. The steps shrink fast: the next would be ~1e-3 of it
# for compact stars, ~3e-2 for faint broad donuts (the noise in their slopes), so the error
# left is below 3e-4 px where the noise alone is 0.02 px, and far below elsewhere.
_CONVERGED = 0.01
_REGATHER = 0.75  # px: a tile moved this far from its whole-pixel cut is cut again
_INFORMATION = 0.995  # share of the information on each motion that the tiles kept hold
_FEW_KEPT = 96  # tiles kept at least (all when there are fewer)
_MOTION = [0, 1, 3, 4, 5, 6]  # the parameters of the motion, in pixels (per `length`)
_SCALED = [*_MOTION, 7]  # those whose columns are made of the reference scaled by the amplitude


@dataclass(frozen=True)
class Model:
    """The reference's side of the fit, per tile."""

    base: np.ndarray  # (n, tile, tile): the smoothed reference
    gx: np.ndarray  # its slopes
    gy: np.ndarray
    curvature: np.ndarray  # its Laplacian
    u: np.ndarray  # (n,): tile centres from the frame centre, in units of `length`
    v: np.ndarray
    local: np.ndarray  # (tile,): pixel offsets in a tile from its centre, same units
    normals: np.ndarray  # (n, 8, 8)
    length: float
    noise: np.ndarray | None = None  # (n, 8, 8): what the reference's noise adds to them
    means: np.ndarray | None = None  # (n, 8): the tile means of the 8 model columns

    def subset(self, keep: np.ndarray) -> Model:
        """The model of the tiles ``keep`` (indices or booleans)."""
        return Model(
            self.base[keep],
            self.gx[keep],
            self.gy[keep],
            self.curvature[keep],
            self.u[keep],
            self.v[keep],
            self.local,
            self.normals[keep],
            self.length,
            None if self.noise is None else self.noise[keep],
            None if self.means is None else self.means[keep],
        )


def _raw_columns(gx, gy, base, curvature, u, v) -> np.ndarray:
    """The 8 model columns from slopes, values, curvature, positions (arrays of one shape)."""
    return np.stack((-gx, -gy, base, -gx * u, -gx * v, -gy * u, -gy * v, curvature))


def _columns_and_means(model: Model, tiles: slice | np.ndarray):
    """The 8 model columns of some tiles less their tile means, (8, n, tile, tile); the means."""
    u = model.u[tiles][:, None, None] + model.local[None, None, :]
    v = model.v[tiles][:, None, None] + model.local[None, :, None]
    columns = _raw_columns(
        model.gx[tiles], model.gy[tiles], model.base[tiles], model.curvature[tiles], u, v
    )
    means = columns.mean(axis=(2, 3))
    return columns - means[:, :, None, None], means


def model_columns(model: Model, tiles: slice | np.ndarray) -> np.ndarray:
    """The 8 model columns of some tiles: (8, n, tile, tile), each less its tile mean."""
    return _columns_and_means(model, tiles)[0]


def with_normals(model: Model, noise: np.ndarray) -> Model:
    """``model`` with each tile's normal matrix, its columns' means and ``noise`` set."""
    normals, means = [], []
    for start in range(0, model.u.size, 256):  # a few tiles at a time: less memory
        columns, mean = _columns_and_means(model, slice(start, start + 256))
        normals.append(np.einsum("atij,btij->tab", columns, columns))
        means.append(mean.T)
    return replace(model, normals=np.concatenate(normals), noise=noise, means=np.concatenate(means))


def _columns_at(model: Model, t: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """The 8 model columns at pixels (i, j) of tiles t, less their tile means: (8, points)."""
    u, v = model.u[t] + model.local[j], model.v[t] + model.local[i]
    at = (t, i, j)
    columns = _raw_columns(model.gx[at], model.gy[at], model.base[at], model.curvature[at], u, v)
    return columns - model.means[t].T


@dataclass(frozen=True)
class FitState:
    """Where a fit ended."""

    theta: np.ndarray  # t_x, t_y, amplitude, m11, m12, m21, m22 (per `length`), blur (px^2)
    basis: np.ndarray  # (8, k): the combinations of them fitted
    tiles: np.ndarray  # indices of the tiles used
    scores: np.ndarray  # (tiles, 8)
    normal: np.ndarray  # (free, free)
    residual: np.ndarray  # (tiles, tile, tile)
    converged: bool
    clusters: np.ndarray  # (tiles,): the block of 2x2 tiles of each
    at: np.ndarray | None = None  # the motion the scores and residual were made at


@dataclass(frozen=True)
class _Cut:
    """The frame's tiles cut at whole pixels, and what depends only on the cut."""

    tiles: np.ndarray  # indices of the tiles cut
    dx: np.ndarray  # (all tiles,): the whole-pixel motion each was cut at
    dy: np.ndarray
    seen: np.ndarray | None  # (tiles, patch, patch): the frame's cleaned patches
    used: np.ndarray | None  # (tiles, tile, tile): pixels not bad (None: all)
    normals: np.ndarray | None  # (tiles, 8, 8): the normal matrices of their used pixels
    model: Model | None  # the reference's model of these tiles


class TileFit:
    """Gauss–Newton steps of one frame's tiles against the reference's model.

    The residuals made are kept: a fit that starts where another stopped (a turn
    fitted after the shift, a fit made again without outlying tiles) takes its
    first step without moving the frame's tiles again.
    """

    def __init__(self, reference: PixelReference, frame: Projections, theta: np.ndarray):
        self.reference = reference
        self.frame = frame
        self.level = saturation(frame)
        self.dropped = ~informative(reference.information, self._inside(theta))
        self._cut: _Cut | None = None
        # by the motion they were made at: the cut, the residual, the tiles' 8 scores
        self._residuals: dict[bytes, tuple[_Cut, np.ndarray, np.ndarray]] = {}

    def drop(self, tiles: np.ndarray) -> None:
        """Leave these tiles out from now on (the residual made is kept for the rest)."""
        self.dropped[tiles] = True
        cut = self._cut
        if cut is None:
            return
        keep = ~self.dropped[cut.tiles]
        self._cut = self._subset(cut, keep)
        self._residuals = {
            key: (self._cut, residual[keep], scores[keep])
            for key, (made, residual, scores) in self._residuals.items()
            if made is cut
        }

    def transmission(self, theta: np.ndarray) -> float:
        """The frame's starlight in the tiles over the reference's, roughly (1: unknown).

        A start for the fit's amplitude: the first steps of the motion are then of
        the right length under cloud.
        """
        cut = self._cut_at(theta)
        if cut.tiles.size == 0:
            return 1.0
        edge = margin(self.reference.smoothing)
        frame = float(np.sum(cut.seen[:, edge:-edge, edge:-edge]))
        reference = float(np.sum(cut.model.base))
        ratio = frame / reference if reference > 0 else 1.0
        return ratio if np.isfinite(ratio) and ratio > 0 else 1.0

    def _cut_at(self, theta: np.ndarray) -> _Cut:
        """The tiles cut where ``theta`` puts them, cut again if they moved off."""
        motion_x, motion_y = self._motion(theta)
        if self._cut is None or _moved_off(self._cut, motion_x, motion_y):
            self._cut = self._gather(theta)
            self._residuals.clear()
        return self._cut

    def _subset(self, cut: _Cut, keep: np.ndarray) -> _Cut:
        """The cut of the tiles where ``keep`` is True."""
        used = None if cut.used is None else cut.used[keep]
        tiles, model = cut.tiles[keep], cut.model.subset(keep)
        return _Cut(tiles, cut.dx, cut.dy, cut.seen[keep], used, cut.normals[keep], model)

    def _made(self, tiles, dx, dy, seen, used) -> _Cut:
        """A cut of ``tiles``, with what depends only on it."""
        model = self.reference._model.subset(tiles)
        return _Cut(tiles, dx, dy, seen, used, _normals(model, used), model)

    def _motion(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The motion at every tile's centre (x, y)."""
        model = self.reference._model
        u, v = model.u, model.v
        return theta[0] + theta[3] * u + theta[4] * v, theta[1] + theta[5] * u + theta[6] * v

    def _whole(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The whole-pixel motion nearest each tile's (x, y)."""
        motion_x, motion_y = self._motion(theta)
        return np.rint(motion_x).astype(int), np.rint(motion_y).astype(int)

    def _inside(self, theta: np.ndarray) -> np.ndarray:
        """Which tiles, moved by ``theta``, lie within the frame."""
        dx, dy = self._whole(theta)
        p = self.reference.patches
        height, width = self.reference.shape
        inside = (p.rows + dy >= 0) & (p.cols + dx >= 0)
        return inside & (p.rows + dy + p.size <= height) & (p.cols + dx + p.size <= width)

    def _gather(self, theta: np.ndarray) -> _Cut:
        """Cut each tile of the frame at the whole pixels nearest its motion."""
        reference = self.reference
        dx, dy = self._whole(theta)
        p = reference.patches
        keep = ~self.dropped & self._inside(theta)
        tiles = np.flatnonzero(keep)
        seen = clean_patches(self.frame, p.subset(tiles), dy[tiles], dx[tiles])
        bright = seen.max(axis=(1, 2), initial=-np.inf) >= self.level
        if bright.any():  # saturated, or nearly so: not linear
            self.dropped[tiles[bright]] = True
            tiles, seen = tiles[~bright], seen[~bright]
        if tiles.size == 0:
            return _Cut(tiles, dx, dy, None, None, None, None)
        edge = margin(reference.smoothing)
        rows, cols = p.rows[tiles] + dy[tiles] + edge, p.cols[tiles] + dx[tiles] + edge
        bad = bad_patches(self.frame, Patches(rows, cols, p.size - 2 * edge))
        return self._made(tiles, dx, dy, seen, None if bad is None else ~bad)

    def _residual_at(self, theta: np.ndarray, cut: _Cut) -> tuple[np.ndarray, np.ndarray]:
        """The residual of the cut's tiles at ``theta`` and their 8 scores, made once."""
        key = theta.tobytes()
        made, residual, scores = self._residuals.get(key, (None, None, None))
        if made is cut:
            return residual, scores
        residual = self._residual(theta, cut)
        if cut.used is not None:
            residual *= cut.used
        scores = _scores(cut.model, residual)
        self._residuals[key] = (cut, residual, scores)
        return residual, scores

    def run(self, theta: np.ndarray, basis: np.ndarray, steps: int = _STEPS) -> FitState | None:
        """Steps from ``theta`` on the combinations ``basis`` (None: the fit fails)."""
        theta = theta.copy()
        converged = False
        for _ in range(steps):
            cut = self._cut_at(theta)
            if cut.tiles.size == 0:
                return None
            residual, scores = self._residual_at(theta, cut)
            scores = scores @ basis
            normals = basis.T @ cut.normals @ basis
            normal = normals.sum(axis=0)
            try:
                solved = np.linalg.solve(normal, scores.sum(axis=0))
            except np.linalg.LinAlgError:
                return None
            step = basis @ solved
            amplitude = theta[2]
            if not (np.all(np.isfinite(step)) and amplitude > 0):
                return None
            step[_SCALED] /= amplitude  # the columns are of the scaled reference
            at = theta.copy()
            theta += step
            if not theta[2] > 0:
                return None
            if np.max(np.abs(step[_MOTION])) < _CONVERGED:
                converged = True
                break
        # the tiles' scores where the fit ends: the last step taken (their sum is then 0)
        scores = scores - normals @ solved
        clusters = self.reference.clusters[cut.tiles]
        return FitState(theta, basis, cut.tiles, scores, normal, residual, converged, clusters, at)

    def _residual(self, theta: np.ndarray, cut: _Cut) -> np.ndarray:
        """Frame tiles moved back less the reference, with the known motion in a tile
        and the known change of seeing."""
        model = cut.model
        motion_x, motion_y = self._motion(theta)
        fraction_x, fraction_y = (motion_x - cut.dx)[cut.tiles], (motion_y - cut.dy)[cut.tiles]
        residual = moved_each(cut.seen, -fraction_x, -fraction_y, self.reference.smoothing)
        amplitude = theta[2]
        residual -= amplitude * model.base
        if theta[7]:
            residual -= (amplitude * theta[7]) * model.curvature
        if np.any(theta[3:]):
            # the current transform moves a tile's pixels a little more than its centre
            lu, lv = model.local[None, None, :], model.local[None, :, None]
            within_x = amplitude * (theta[3] * lu + theta[4] * lv)
            within_y = amplitude * (theta[5] * lu + theta[6] * lv)
            residual += model.gx * within_x + model.gy * within_y
        residual -= residual.mean(axis=(1, 2), keepdims=True)
        return residual


def _normals(model: Model, used: np.ndarray | None) -> np.ndarray:
    """Each tile's normal matrix, less the frame's bad pixels: (tiles, 8, 8)."""
    normals = model.normals
    corrected = normals - model.noise
    plain, less = normals.sum(axis=0), corrected.sum(axis=0)
    if np.all(np.linalg.eigvalsh(less) > 0.1 * np.linalg.eigvalsh(plain)):
        normals = corrected  # else too little signal to say: keep the plain one
    if used is None:
        return normals
    t, i, j = np.nonzero(~used)  # in order of the tiles
    columns = _columns_at(model, t, i, j).T
    tiles, first = np.unique(t, return_index=True)
    normals = normals.copy()
    normals[tiles] -= np.add.reduceat(columns[:, :, None] * columns[:, None, :], first)
    return normals


def information(model: Model, basis: np.ndarray) -> np.ndarray:
    """Each tile's information on each combination of ``basis``: (tiles, k)."""
    signal = model.normals if model.noise is None else model.normals - model.noise
    return np.maximum(np.diagonal(basis.T @ signal @ basis, axis1=1, axis2=2), 0.0)


def informative(information: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """The candidate tiles that hold most of the information on each motion.

    For each motion (a column of ``information``: a shift along x or y, a turn, a
    change of scale ...) the candidates richest in it are kept until they hold
    `_INFORMATION` of the information of all candidates (the share of the Fisher
    information, hence of the precision's square, that a least-squares fit on
    them keeps), and at least `_FEW_KEPT` of them: the few bright stars that
    carry most fields' light are kept, the many faint ones that add little to
    them are not touched. Returns booleans over all tiles.
    """
    keep = np.zeros(information.shape[0], dtype=bool)
    index = np.flatnonzero(candidates)
    if index.size == 0:  # no tile lies within the frame where the motion puts it
        return keep
    for column in information[index].T:
        ranked = np.argsort(column)[::-1]
        share = np.cumsum(column[ranked])
        enough = ranked.size
        if share[-1] > 0:
            enough = int(np.searchsorted(share, _INFORMATION * share[-1])) + 1
        keep[index[ranked[: max(enough, _FEW_KEPT)]]] = True
    return keep


def noise_normals(model: Model, count: int, noise: float, smoothing: float) -> np.ndarray:
    """What the reference's own noise adds, on average, to each tile's normal matrix.

    The model columns are made from the noisy reference: their squares hold its
    noise's energy besides the signal's. Left in, it makes the fit's steps too short
    and, worse, its uncertainty too small (by two on faint broad donuts).
    """
    smooth, slope, curvature, cross = noise_gains(smoothing)
    lu, lv = np.meshgrid(model.local, model.local)  # offsets within a tile (x, y)
    extra = np.zeros((count, 8, 8))
    for t in range(count):
        u, v = (model.u[t] + lu).ravel(), (model.v[t] + lv).ravel()
        weights = np.stack((np.ones_like(u), u, v))
        moments = weights @ weights.T * noise**2 * slope
        for group in ((0, 3, 4), (1, 5, 6)):
            extra[t][np.ix_(group, group)] = moments
        extra[t][np.ix_((2, 7), (2, 7))] = (
            u.size * noise**2 * np.array([[smooth, cross], [cross, curvature]])
        )
    return extra


def _moved_off(cut: _Cut, motion_x: np.ndarray, motion_y: np.ndarray) -> bool:
    """Whether a tile has moved so far from where it was cut that it must be cut again."""
    if cut.tiles.size == 0:
        return False
    far = np.maximum(np.abs(motion_x - cut.dx), np.abs(motion_y - cut.dy))[cut.tiles]
    return bool(np.max(far) > _REGATHER)


def _scores(model: Model, residual: np.ndarray) -> np.ndarray:
    """Each tile's products of the 8 model columns with the residual: (tiles, 8)."""
    local = model.local
    sums = []
    for slope in (model.gx, model.gy):
        product = slope * residual
        along_rows = product.sum(axis=2)  # (tiles, i): summed over j
        along_cols = product.sum(axis=1)  # (tiles, j): summed over i
        sums.append((along_rows.sum(axis=1), along_cols @ local, along_rows @ local))
    (gx_sum, gx_u, gx_v), (gy_sum, gy_u, gy_v) = sums
    u, v = model.u, model.v
    base = np.einsum("tij,tij->t", model.base, residual)
    curvature = np.einsum("tij,tij->t", model.curvature, residual)
    return np.stack(
        (
            -gx_sum,
            -gy_sum,
            base,
            -(u * gx_sum + gx_u),
            -(v * gx_sum + gx_v),
            -(u * gy_sum + gy_u),
            -(v * gy_sum + gy_v),
            curvature,
        ),
        axis=1,
    )
