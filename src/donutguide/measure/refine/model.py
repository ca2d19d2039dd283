"""The reference's side of the pixel fit: its tiles' model columns and normal matrices.

`Model` holds the reference's smoothed tiles, their exact slopes and Laplacian, where
they lie, and the normal matrices of the eight parameters of the fit (a shift at the
frame centre, the frame's transmission, a 2x2 matrix about the centre, a change of
seeing), less what the reference's own noise adds to them. The functions here make
those matrices, correct them for a frame's bad pixels and for a blur, and choose the
tiles that carry the information. Used by `donutguide.measure.refine.fit`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from donutguide.measure.arrays import nonzero
from donutguide.measure.refine.tiles import noise_gains

__all__ = [
    "TILE_DTYPE",
    "Model",
    "blur_normals",
    "frame_normals",
    "information",
    "informative",
    "model_columns",
    "noise_normals",
    "signal_normals",
    "with_normals",
]

_INFORMATION = 0.99  # share of the information on each motion that the tiles kept hold
_FEW_KEPT = 96  # tiles kept at least (all when there are fewer)
# the tiles' values, the reference's here and the frame's in `fit`, are float32: a fit
# step's products cost a quarter of float64's, and the rounding (6e-8 of a star's peak)
# is a thousand times below the photon noise of the faintest tile kept; the normal
# matrices, the tiles' scores summed and the steps are float64
TILE_DTYPE = np.float32
_TILE_VALUES = ("base", "gx", "gy", "curvature", "curvature_x", "curvature_y")


@dataclass(frozen=True)
class Model:
    """The reference's side of the fit, per tile."""

    base: np.ndarray  # (n, tile, tile): the smoothed reference
    gx: np.ndarray  # its slopes
    gy: np.ndarray
    curvature: np.ndarray  # its Laplacian
    curvature_x: np.ndarray | None  # the Laplacian's slopes (None: left out of a subset)
    curvature_y: np.ndarray | None
    u: np.ndarray  # (n,): tile centres from the frame centre, in units of `length`
    v: np.ndarray
    local: np.ndarray  # (tile,): pixel offsets in a tile from its centre, same units
    normals: np.ndarray  # (n, 8, 8)
    length: float
    noise: np.ndarray | None = None  # (n, 8, 8): what the reference's noise adds to them
    means: np.ndarray | None = None  # (n, 8): the tile means of the 8 model columns

    def subset(self, keep: np.ndarray, blurred: bool = False) -> Model:
        """The model of the tiles ``keep`` (indices or booleans); the Laplacian's slopes,
        needed only for a frame whose stars are blurred, with ``blurred``."""
        slopes = blurred and self.curvature_x is not None
        return Model(
            self.base[keep],
            self.gx[keep],
            self.gy[keep],
            self.curvature[keep],
            self.curvature_x[keep] if slopes else None,
            self.curvature_y[keep] if slopes else None,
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


def _columns_and_means(model: Model, tiles: slice | np.ndarray, blurred: bool = False):
    """The 8 model columns of some tiles less their tile means, (8, n, tile, tile); the means.

    With ``blurred``, their derivatives with the blur instead (the last one left 0).
    """
    u = model.u[tiles][:, None, None] + model.local[None, None, :]
    v = model.v[tiles][:, None, None] + model.local[None, :, None]
    if blurred:
        values = model.curvature_x, model.curvature_y, model.curvature, None
    else:
        values = model.gx, model.gy, model.base, model.curvature
    gx, gy, base, curvature = (None if a is None else a[tiles].astype(float) for a in values)
    columns = _raw_columns(gx, gy, base, np.zeros_like(base) if blurred else curvature, u, v)
    means = columns.mean(axis=(2, 3))
    return columns - means[:, :, None, None], means


def model_columns(model: Model, tiles: slice | np.ndarray) -> np.ndarray:
    """The 8 model columns of some tiles: (8, n, tile, tile), each less its tile mean."""
    return _columns_and_means(model, tiles)[0]


def with_normals(model: Model, noise: np.ndarray) -> Model:
    """``model`` with each tile's normal matrix, its columns' means and ``noise`` set, its
    tiles' values in float32 (the normal matrices are made from them as they are then)."""
    values = {
        name: None if a is None else a.astype(TILE_DTYPE)
        for name, a in ((name, getattr(model, name)) for name in _TILE_VALUES)
    }
    model = replace(model, **values)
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
    gx, gy, base, curvature = (
        a[at].astype(float) for a in (model.gx, model.gy, model.base, model.curvature)
    )
    columns = _raw_columns(gx, gy, base, curvature, u, v)
    return columns - model.means[t].T


def blur_normals(model: Model, blur: float, used: np.ndarray | None) -> np.ndarray:
    """What the blur adds to the tiles' normal matrices, summed: (8, 8).

    The frame's stars are the reference's blurred by ``blur``: a shift of the frame
    changes the residual by the blurred model's slopes, not by the reference's.
    """
    total = np.zeros((8, 8))
    for start in range(0, model.u.size, 256):  # a few tiles at a time: less memory
        tiles = slice(start, start + 256)
        columns, _ = _columns_and_means(model, tiles)
        change, _ = _columns_and_means(model, tiles, blurred=True)
        if used is not None:
            columns = columns * used[tiles]
        total += columns.reshape(8, -1) @ change.reshape(8, -1).T
    return blur * total


def signal_normals(model: Model) -> tuple[np.ndarray, np.ndarray | None]:
    """Each tile's normal matrix less what the reference's noise adds, and that (or, when
    too little signal is left to say, the plain ones and None)."""
    normals = model.normals
    corrected = normals - model.noise
    plain, less = normals.sum(axis=0), corrected.sum(axis=0)
    if np.all(np.linalg.eigvalsh(less) > 0.1 * np.linalg.eigvalsh(plain)):
        return corrected, model.noise
    return normals, None


def frame_normals(model: Model, used: np.ndarray | None, signal: tuple):
    """Each tile's normal matrix, less the frame's bad pixels: (tiles, 8, 8); and what the
    reference's noise was taken to add to them. ``signal`` is `signal_normals` of
    ``model`` (made once for the frames that use the same tiles)."""
    normals, noise = signal
    if used is None:
        return normals, noise
    t, i, j = nonzero(~used)  # in order of the tiles
    columns = _columns_at(model, t, i, j).T
    tiles, first = np.unique(t, return_index=True)
    normals = normals.copy()
    normals[tiles] -= np.add.reduceat(columns[:, :, None] * columns[:, None, :], first)
    return normals, noise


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
