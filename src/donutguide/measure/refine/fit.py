"""Gauss–Newton steps of a frame's tiles against the reference's model of them.

The reference's side is its `donutguide.measure.refine.model.Model`. The frame's side
(`TileFit`): its tiles cut at the whole pixels nearest the current motion, moved
back by the rest, and the steps of the eight parameters (a shift at the frame
centre, the frame's transmission, a 2x2 matrix about the centre, a change of
seeing). Used by `donutguide.measure.refine.pixels`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from donutguide.measure.clean.projections import Projections
from donutguide.measure.clean.starlight import Patches, bad_patches, saturation, starlight_patches
from donutguide.measure.refine.model import TILE_DTYPE, Model, blur_normals, frame_normals
from donutguide.measure.refine.tiles import margin, moved_each

if TYPE_CHECKING:
    from donutguide.measure.refine.pixels import PixelReference

__all__ = ["FitState", "TileFit"]

_STEPS = 30
# px: a step this small ends the fit. The steps shrink fast: the next would be ~1e-3 of it
# for compact stars, ~3e-2 for faint broad donuts (the noise in their slopes), so the error
# left is below 3e-4 px where the noise alone is 0.02 px, and far below elsewhere.
_CONVERGED = 0.01
_REGATHER = 0.75  # px: a tile moved this far from its whole-pixel cut is cut again
# the parameters whose columns are made of the reference scaled by the amplitude: the
# motion, in pixels (per `length`), and the blur
_SCALED = [0, 1, 3, 4, 5, 6, 7]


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
    at: np.ndarray | None = None  # the motion the scores and residual were made at
    normals: np.ndarray | None = None  # (tiles, k, k): each tile's share of ``normal``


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
    noise: np.ndarray | None = None  # (tiles, 8, 8): what the reference's noise adds to them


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
        self.dropped = ~reference.chosen(self._inside(theta))
        self._cut: _Cut | None = None
        # by the motion they were made at: the cut, the residual, the tiles' 8 scores
        self._residuals: dict[bytes, tuple[_Cut, np.ndarray, np.ndarray]] = {}

    def drop(self, tiles: np.ndarray) -> None:
        """Leave these tiles out from now on (the residual made is kept for the rest)."""
        self.dropped[tiles] = True
        cut = self._cut
        if cut is None or cut.model is None:  # none cut yet, or none left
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
        noise = None if cut.noise is None else cut.noise[keep]
        return _Cut(tiles, cut.dx, cut.dy, cut.seen[keep], used, cut.normals[keep], model, noise)

    def _made(self, tiles, dx, dy, seen, used) -> _Cut:
        """A cut of ``tiles``, with what depends only on it."""
        model, signal = self.reference.subset(tiles)
        normals, noise = frame_normals(model, used, signal)
        return _Cut(tiles, dx, dy, seen, used, normals, model, noise)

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
        seen = starlight_patches(
            self.frame, p.subset(tiles), dy[tiles], dx[tiles], dtype=TILE_DTYPE
        )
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
        if cut.noise is not None:
            # the residual holds the reference's noise, as the blur's column does: their
            # products hold its energy, which would seem a blur (the normal matrices have
            # been cleared of it); the slopes' columns are odd, their products hold none
            noise = cut.noise[:, 7]
            scores[:, 7] += theta[2] * (noise[:, 2] + theta[7] * noise[:, 7])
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
            if np.max(np.abs(step[_SCALED])) < _CONVERGED:  # the blur too, in px^2
                converged = True
                break
        # the tiles' scores where the fit ends: the last step taken (their sum is then 0)
        scores = scores - normals @ solved
        return FitState(theta, basis, cut.tiles, scores, normal, residual, converged, at, normals)

    def jacobian(self, state: FitState) -> np.ndarray:
        """How the scores of the fit that ended in ``state`` change with its combinations.

        The normal matrix, unless the frame's stars are the reference's blurred: a shift
        of the frame then changes the residual by the blurred model's slopes, not by the
        reference's, and less (the uncertainty is larger than the normal matrix says).
        """
        cut, blur = self._cut, state.theta[7]
        if not blur or cut is None or not np.array_equal(cut.tiles, state.tiles):
            return state.normal
        change = blur_normals(self.reference._model.subset(cut.tiles, blurred=True), blur, cut.used)
        return state.normal + state.basis.T @ change @ state.basis

    def _residual(self, theta: np.ndarray, cut: _Cut) -> np.ndarray:
        """Frame tiles moved back less the reference, with the known motion in a tile
        and the known change of seeing."""
        model = cut.model
        motion_x, motion_y = self._motion(theta)
        fraction_x, fraction_y = (motion_x - cut.dx)[cut.tiles], (motion_y - cut.dy)[cut.tiles]
        residual = moved_each(cut.seen, -fraction_x, -fraction_y, self.reference.smoothing)
        amplitude = float(theta[2])  # a Python float: the products keep the tiles' dtype
        residual -= amplitude * model.base
        if theta[7]:
            residual -= (amplitude * float(theta[7])) * model.curvature
        if np.any(theta[3:]):
            # the current transform moves a tile's pixels a little more than its centre
            lu, lv = model.local[None, None, :], model.local[None, :, None]
            within_x = (amplitude * (theta[3] * lu + theta[4] * lv)).astype(residual.dtype)
            within_y = (amplitude * (theta[5] * lu + theta[6] * lv)).astype(residual.dtype)
            residual += model.gx * within_x + model.gy * within_y
        residual -= (np.einsum("tij->t", residual) / residual[0].size)[:, None, None]
        return residual


def _moved_off(cut: _Cut, motion_x: np.ndarray, motion_y: np.ndarray) -> bool:
    """Whether a tile has moved so far from where it was cut that it must be cut again."""
    if cut.tiles.size == 0:
        return False
    far = np.maximum(np.abs(motion_x - cut.dx), np.abs(motion_y - cut.dy))[cut.tiles]
    return bool(np.max(far) > _REGATHER)


def _scores(model: Model, residual: np.ndarray) -> np.ndarray:
    """Each tile's products of the 8 model columns with the residual: (tiles, 8).

    The sums are ``np.einsum``'s: a third of what ``sum(axis=...)`` costs on tiles.
    """
    local = model.local
    sums = []
    for slope in (model.gx, model.gy):
        product = slope * residual
        along_rows = np.einsum("tij->ti", product)  # summed over j
        along_cols = np.einsum("tij->tj", product)  # summed over i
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
