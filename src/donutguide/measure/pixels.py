"""The 2-D refinement: the motion from the pixels near stars, at the photon limit.

The projections find the shift to a fraction of a pixel; the pixels hold several
times more information than the projections (eight times more in a sky-limited
field), and they see a field turn. The reference is cut into tiles and only those
that carry starlight are kept (`donutguide.measure.tiles`). Both frames are
smoothed by a Gaussian of 1.5 to 2 px (broader for broad stars: noise in the slopes
of faint broad stars would otherwise bias the fit); the reference's smoothed tiles
and their exact slopes are made once. For each frame, each tile is moved back by
the motion the current transform gives at its centre, and a Gauss–Newton
(Lucas–Kanade) step fits the residual motion (a shift at the frame centre and a
2x2 matrix: turn, scale, shear), the frame's transmission and a sky offset in each
tile. The shift alone is fitted first, then the whole transform.

The uncertainty comes from the scatter of the tiles' contributions to the fit (a
cluster-robust sandwich), so it holds whatever the noise's correlation within a
tile and grows when the model misfits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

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
    moved_each,
    noise_gains,
    rms_width,
    saturation,
    smoothed_gradient,
)

__all__ = ["PixelMatch", "PixelReference"]

_MAX_SMOOTHING = 2.0  # px: Gaussian sigma of the smoothing of broad stars, at most
_SMOOTHING_PER_WIDTH = 0.5  # smoothing sigma per unit of the stars' rms width
_MIN_SMOOTHING = 1.5  # px: and at least (below, sampling the kernel would alias)
_MIN_BIN = 4
_STEPS = 30
_CONVERGED = 1e-3  # px: a step this small ends the fit (the next would be ~1e-4 of it)
_FEW_TILES = 12  # with fewer, the scatter of the tiles is not trusted alone
_OUTLIER_SIGMAS = 8.0  # a tile's score this far out of the others' spread is left out
_MIN_SPAN = 0.25  # the tiles must spread over this share of the frame to fit a turn
# the motions fitted, as combinations of the 7 parameters (t_x, t_y, amplitude, m11, m12,
# m21, m22): a shift, or a shift with a turn and a change of scale (m11 = m22, m12 = -m21)
_SHIFT = np.eye(7)[:, :3]
_SIMILARITY = np.zeros((7, 5))
_SIMILARITY[[0, 1, 2], [0, 1, 2]] = 1.0
_SIMILARITY[[3, 6], 3] = 1.0
_SIMILARITY[[5, 4], 4] = [1.0, -1.0]
_TURN_SIGMAS = 5.0  # a turn and scale change kept when this many sigmas from none (jointly)
_REGATHER = 0.75  # px: a tile moved this far from its whole-pixel cut is cut again


@dataclass(frozen=True)
class PixelMatch:
    """The refined motion and what it rests on.

    Attributes
    ----------
    x, y : float
        Star motion at the frame centre (pixels).
    sigma_x, sigma_y : float
        One-sigma uncertainty of ``x`` and ``y`` (pixels).
    rotation : float
        Degrees the stars turned about the centre, positive from +x toward +y.
    scale : float
        Star separations in the frame over the reference's.
    matrix : ndarray, shape (2, 2)
        The fitted linear part: a star at ``p`` moves to ``c + t + matrix @ (p - c)``.
    amplitude : float
        Frame starlight over the reference's in the tiles.
    tiles : int
        Tiles used.
    converged : bool
        Whether the fit converged within the allowed steps.
    plain : (float, float)
        The shift alone fitted first (no turn): the mean motion of the tiles, which is
        what the projections measure.
    """

    x: float
    y: float
    sigma_x: float
    sigma_y: float
    rotation: float
    scale: float
    matrix: np.ndarray
    amplitude: float
    tiles: int
    converged: bool
    plain: tuple[float, float] = (math.nan, math.nan)


@dataclass(frozen=True)
class _Model:
    """The reference's side of the fit, per tile."""

    base: np.ndarray  # (n, tile, tile): the smoothed reference
    gx: np.ndarray  # its slopes
    gy: np.ndarray
    u: np.ndarray  # (n,): tile centres from the frame centre, in units of `length`
    v: np.ndarray
    local: np.ndarray  # (tile,): pixel offsets in a tile from its centre, same units
    normals: np.ndarray  # (n, 7, 7)
    length: float
    noise: np.ndarray | None = None  # (n, 7, 7): what the reference's noise adds to them


def _columns(model: _Model, tiles: slice | np.ndarray) -> np.ndarray:
    """The 7 model columns of some tiles: (7, n, tile, tile), each less its tile mean."""
    gx, gy, base = model.gx[tiles], model.gy[tiles], model.base[tiles]
    u = model.u[tiles][:, None, None] + model.local[None, None, :]
    v = model.v[tiles][:, None, None] + model.local[None, :, None]
    columns = np.stack((-gx, -gy, base, -gx * u, -gx * v, -gy * u, -gy * v))
    return columns - columns.mean(axis=(2, 3), keepdims=True)


class PixelReference:
    """The reference's tiles that carry starlight, ready to refine motions on.

    Parameters
    ----------
    reference : Projections
        The reference's projections: its pixels, sky, fixed pattern and defects.
    """

    def __init__(self, reference: Projections):
        self.shape = reference.pixels.shape
        self.noise = noise = float(reference.sky.noise)
        start = margin(_MAX_SMOOTHING)  # the tiles leave room for their margins
        usable = min(self.shape) - 2 * start
        self.tile = tile = min(TILE, (usable // _MIN_BIN) * _MIN_BIN)
        self.smoothing = _MIN_SMOOTHING
        self.patches = Patches(np.empty(0, int), np.empty(0, int), max(tile, 0))
        self._model: _Model | None = None
        if tile < _MIN_BIN or not noise > 0:
            return
        clean = clean_block(reference, slice(0, self.shape[0]), slice(0, self.shape[1]))
        rows, cols = find_tiles(clean[start:-start, start:-start], noise, tile)
        if rows.size == 0:
            return
        rows, cols = start + rows * tile, start + cols * tile  # top-left corners
        cores = Patches(rows, cols, tile).of(clean)
        self.smoothing = float(
            np.clip(_SMOOTHING_PER_WIDTH * rms_width(cores, noise), _MIN_SMOOTHING, _MAX_SMOOTHING)
        )
        edge = margin(self.smoothing)
        inside = cores.max(axis=(1, 2)) < saturation(reference)
        if not inside.any():
            return
        self.patches = Patches(rows[inside] - edge, cols[inside] - edge, tile + 2 * edge)
        self._model = self._fit_model(self.patches.of(clean), bad_pixels(reference))
        self.clusters = np.arange(int(inside.sum()))  # each tile its own block

    def _fit_model(self, patches: np.ndarray, bad: np.ndarray | None) -> _Model:
        """Smoothed reference tiles, their slopes, where they lie; the normal matrices."""
        edge = margin(self.smoothing)
        base = moved(patches, 0.0, 0.0, self.smoothing)
        gx, gy = smoothed_gradient(patches, self.smoothing)
        if bad is not None:
            used = ~self.patches.of(bad)[:, edge:-edge, edge:-edge]
            base, gx, gy = base * used, gx * used, gy * used
        height, width = self.shape
        length = 0.5 * max(height, width)
        half = 0.5 * (self.tile - 1)
        u = (self.patches.cols + edge + half - 0.5 * (width - 1)) / length
        v = (self.patches.rows + edge + half - 0.5 * (height - 1)) / length
        local = (np.arange(self.tile) - half) / length
        model = _Model(base, gx, gy, u, v, local, np.empty(0), length)
        normals = np.concatenate(
            [
                np.einsum("atij,btij->tab", c, c)
                for c in (_columns(model, slice(k, k + 256)) for k in range(0, u.size, 256))
            ]
        )
        noise = _noise_normals(model, self.patches.rows.size, self.noise, self.smoothing)
        return _Model(base, gx, gy, u, v, local, normals, length, noise)

    def refine(self, frame: Projections, start) -> PixelMatch | None:
        """Refine ``start`` (x, y) on the pixels of ``frame``; None where it cannot.

        Tiles whose contribution stands far out of the others' (a saturated or
        variable star, a satellite trail, a star that is not in the reference)
        are left out and the fit is made again without them.
        """
        x, y = float(start[0]), float(start[1])
        if self._model is None or not (np.isfinite(x) and np.isfinite(y)):
            return None
        fit = _Fit(self, frame)
        theta = np.array([x, y, 1.0, 0.0, 0.0, 0.0, 0.0])
        state = fit.run(theta, _SHIFT)
        plain = (math.nan, math.nan) if state is None else tuple(map(float, state.theta[:2]))
        if state is not None and self._spread() >= _MIN_SPAN:
            turned = fit.run(state.theta, _SIMILARITY)
            if turned is not None and _turned(turned):
                state = turned
        if state is not None:
            outliers = _outliers(state, self._model.normals[state.tiles])
            if outliers.any():
                fit.drop(state.tiles[outliers])
                state = fit.run(state.theta, state.basis)
        if state is None:
            return None
        return replace(_match(state, self._model), plain=plain)

    def _spread(self) -> float:
        """How far the tiles spread across the frame (0 to ~1)."""
        model = self._model
        return float(max(np.ptp(model.u), np.ptp(model.v)) / 2.0)


@dataclass(frozen=True)
class _State:
    """Where a fit ended."""

    theta: np.ndarray  # t_x, t_y, amplitude, m11, m12, m21, m22 (per `length`)
    basis: np.ndarray  # (7, k): the combinations of them fitted
    tiles: np.ndarray  # indices of the tiles used
    scores: np.ndarray  # (tiles, 7)
    normal: np.ndarray  # (free, free)
    residual: np.ndarray  # (tiles, tile, tile)
    converged: bool
    clusters: np.ndarray  # (tiles,): the block of 2x2 tiles of each


class _Fit:
    """Gauss–Newton steps of one frame's tiles against the reference's model."""

    def __init__(self, reference: PixelReference, frame: Projections):
        self.reference = reference
        self.frame = frame
        self.bad = bad_pixels(frame)
        self.level = saturation(frame)
        self.dropped = np.zeros(reference.patches.rows.size, dtype=bool)
        self._cut: tuple | None = None

    def drop(self, tiles: np.ndarray) -> None:
        """Leave these tiles out from now on."""
        self.dropped[tiles] = True
        self._cut = None

    def _motion(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The motion at every tile's centre (x, y)."""
        model = self.reference._model
        u, v = model.u, model.v
        return theta[0] + theta[3] * u + theta[4] * v, theta[1] + theta[5] * u + theta[6] * v

    def _gather(self, theta: np.ndarray):
        """Cut each tile of the frame at the whole pixels nearest its motion."""
        reference = self.reference
        motion_x, motion_y = self._motion(theta)
        dx, dy = np.rint(motion_x).astype(int), np.rint(motion_y).astype(int)
        p = reference.patches
        height, width = reference.shape
        keep = ~self.dropped & (p.rows + dy >= 0) & (p.cols + dx >= 0)
        keep &= (p.rows + dy + p.size <= height) & (p.cols + dx + p.size <= width)
        tiles = np.flatnonzero(keep)
        if tiles.size == 0:
            self._cut = (tiles, dx, dy, None, None)
            return
        seen = clean_patches(self.frame, p.subset(keep), dy[keep], dx[keep])
        used = None
        if self.bad is not None:
            edge = margin(reference.smoothing)
            inner = p.subset(keep).of(self.bad, dy[keep], dx[keep])[:, edge:-edge, edge:-edge]
            used = ~inner if inner.any() else None
        bright = seen.max(axis=(1, 2)) >= self.level
        if bright.any():
            self.dropped[tiles[bright]] = True
            return self._gather(theta)
        self._cut = (tiles, dx, dy, seen, used)

    def run(self, theta: np.ndarray, basis: np.ndarray) -> _State | None:
        """Steps from ``theta`` on the combinations ``basis`` (None: the fit fails)."""
        model = self.reference._model
        theta = theta.copy()
        converged = False
        for _ in range(_STEPS):
            motion_x, motion_y = self._motion(theta)
            if self._cut is None or _moved_off(self._cut, motion_x, motion_y):
                self._gather(theta)
            tiles, dx, dy, seen, used = self._cut
            if tiles.size == 0:
                return None
            residual = self._residual(theta, tiles, seen, motion_x - dx, motion_y - dy)
            if used is not None:
                residual *= used
            scores = _scores(model, tiles, residual) @ basis
            normal = basis.T @ self._normal(tiles, used) @ basis
            try:
                step = basis @ np.linalg.solve(normal, scores.sum(axis=0))
            except np.linalg.LinAlgError:
                return None
            amplitude = theta[2]
            if not (np.all(np.isfinite(step)) and amplitude > 0):
                return None
            step[[0, 1, 3, 4, 5, 6]] /= amplitude  # the columns are of the scaled reference
            theta += step
            if not theta[2] > 0:
                return None
            if np.max(np.abs(step[[0, 1, 3, 4, 5, 6]])) < _CONVERGED:
                converged = True
                break
        clusters = self.reference.clusters[tiles]
        return _State(theta, basis, tiles, scores, normal, residual, converged, clusters)

    def _residual(self, theta, tiles, seen, fraction_x, fraction_y) -> np.ndarray:
        """Frame tiles moved back less the reference, with the known motion in a tile."""
        model = self.reference._model
        smoothing = self.reference.smoothing
        amplitude = theta[2]
        back = moved_each(seen, -fraction_x[tiles], -fraction_y[tiles], smoothing)
        residual = back - amplitude * model.base[tiles]
        # the current transform moves a tile's pixels a little more than its centre
        lu, lv = model.local[None, None, :], model.local[None, :, None]
        within_x = theta[3] * lu + theta[4] * lv
        within_y = theta[5] * lu + theta[6] * lv
        residual += amplitude * (model.gx[tiles] * within_x + model.gy[tiles] * within_y)
        return residual - residual.mean(axis=(1, 2), keepdims=True)

    def _normal(self, tiles: np.ndarray, used: np.ndarray | None) -> np.ndarray:
        """The normal matrix of the tiles, less the frame's bad pixels."""
        model = self.reference._model
        normal = model.normals[tiles].sum(axis=0)
        corrected = normal - model.noise[tiles].sum(axis=0)
        if np.all(np.linalg.eigvalsh(corrected) > 0.1 * np.linalg.eigvalsh(normal)):
            normal = corrected  # else too little signal to say: keep the plain one
        if used is None:
            return normal
        t, i, j = np.nonzero(~used)
        columns = _columns(model, tiles)[:, t, i, j]
        return normal - columns @ columns.T


def _noise_normals(model: _Model, count: int, noise: float, smoothing: float) -> np.ndarray:
    """What the reference's own noise adds, on average, to each tile's normal matrix.

    The model columns are made from the noisy reference: their squares hold its
    noise's energy besides the signal's. Left in, it makes the fit's steps too short
    and, worse, its uncertainty too small (by two on faint broad donuts).
    """
    smooth, slope = noise_gains(smoothing)
    lu, lv = np.meshgrid(model.local, model.local)  # offsets within a tile (x, y)
    extra = np.zeros((count, 7, 7))
    for t in range(count):
        u, v = (model.u[t] + lu).ravel(), (model.v[t] + lv).ravel()
        weights = np.stack((np.ones_like(u), u, v))
        moments = weights @ weights.T * noise**2 * slope
        for group in ((0, 3, 4), (1, 5, 6)):
            extra[t][np.ix_(group, group)] = moments
        extra[t, 2, 2] = u.size * noise**2 * smooth
    return extra


def _moved_off(cut, motion_x: np.ndarray, motion_y: np.ndarray) -> bool:
    tiles, dx, dy = cut[0], cut[1], cut[2]
    if tiles.size == 0:
        return False
    far = np.maximum(np.abs(motion_x - dx), np.abs(motion_y - dy))[tiles]
    return bool(np.max(far) > _REGATHER)


def _scores(model: _Model, tiles: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """Each tile's products of the 7 model columns with the residual: (tiles, 7)."""
    gx_r = np.einsum("tij,tij->tij", model.gx[tiles], residual)
    gy_r = np.einsum("tij,tij->tij", model.gy[tiles], residual)
    local = model.local
    sums = []
    for product in (gx_r, gy_r):
        total = product.sum(axis=(1, 2))
        along_u = np.einsum("tij,j->t", product, local)
        along_v = np.einsum("tij,i->t", product, local)
        sums.append((total, along_u, along_v))
    (gx_sum, gx_u, gx_v), (gy_sum, gy_u, gy_v) = sums
    u, v = model.u[tiles], model.v[tiles]
    base = np.einsum("tij,tij->t", model.base[tiles], residual)
    return np.stack(
        (
            -gx_sum,
            -gy_sum,
            base,
            -(u * gx_sum + gx_u),
            -(v * gx_sum + gx_v),
            -(u * gy_sum + gy_u),
            -(v * gy_sum + gy_v),
        ),
        axis=1,
    )


def _outliers(state: _State, normals: np.ndarray) -> np.ndarray:
    """Tiles whose scores, in units of their own spread, stand far out of the rest."""
    basis = state.basis
    own = np.einsum("ak,tab,bk->tk", basis, normals, basis)
    z = np.abs(state.scores / np.sqrt(np.maximum(own, 1e-300)))
    spread = MAD_TO_SIGMA * np.median(z, axis=0)
    return np.any(z > _OUTLIER_SIGMAS * np.maximum(spread, 1e-300), axis=1)


def _match(state: _State, model: _Model) -> PixelMatch:
    """The result of a fit, in pixels and degrees."""
    theta = state.theta
    amplitude = theta[2]
    sigma = _sandwich(state, _effective_blocks(state, model.normals)) / abs(amplitude)
    matrix = np.eye(2) + np.array([[theta[3], theta[4]], [theta[5], theta[6]]]) / model.length
    cosine = 0.5 * (matrix[0, 0] + matrix[1, 1])
    sine = 0.5 * (matrix[1, 0] - matrix[0, 1])
    return PixelMatch(
        x=float(theta[0]),
        y=float(theta[1]),
        sigma_x=float(sigma[0]),
        sigma_y=float(sigma[1]),
        rotation=math.degrees(math.atan2(sine, cosine)),
        scale=float(math.hypot(cosine, sine)),
        matrix=matrix,
        amplitude=float(amplitude),
        tiles=int(state.tiles.size),
        converged=state.converged,
    )


def _turned(state: _State) -> bool:
    """Whether the fitted turn and change of scale stand clearly apart from none.

    The bar is high: with the few bright stars that carry most fields' light, the
    tiles' scatter says only roughly how well the turn is known (a field that did
    not turn gives up to ~3 sigmas; turns of 0.05 degrees or more, tens to hundreds).
    """
    covariance = _covariance(state)[3:5, 3:5]
    change = state.theta[[3, 5]] * state.theta[2]  # as fitted: scaled by the amplitude
    try:
        distance = float(change @ np.linalg.solve(covariance, change))
    except np.linalg.LinAlgError:
        return False
    return distance > _TURN_SIGMAS**2


def _covariance(state: _State) -> np.ndarray:
    """Sandwich covariance of the fitted combinations (amplitude-scaled).

    The tiles' scores are summed over blocks of 2x2 tiles first: the pieces of one
    star cut by tile edges misfit together (a change of seeing, a donut that
    changed shape), and their scores often cancel in the fit as they should in the
    error.
    """
    scores = _blocks(state.scores, state.clusters)
    n, k = scores.shape
    inverse = np.linalg.inv(state.normal)
    centred = scores - scores.mean(axis=0)
    return inverse @ (centred.T @ centred * (n / max(n - k, 1))) @ inverse


def _effective_blocks(state: _State, normals: np.ndarray) -> float:
    """How many blocks of tiles carry the shift's information, in effect (Kish's number)."""
    information = normals[state.tiles, 0, 0] + normals[state.tiles, 1, 1]
    per_block = _blocks(information[:, None], state.clusters)[:, 0]
    total = float(per_block.sum())
    return total**2 / float(np.sum(per_block**2)) if total > 0 else 0.0


def _blocks(scores: np.ndarray, clusters: np.ndarray) -> np.ndarray:
    """Scores summed within each cluster of tiles."""
    _, index = np.unique(clusters, return_inverse=True)
    return np.stack([np.bincount(index, scores[:, k]) for k in range(scores.shape[1])], axis=1)


def _sandwich(state: _State, blocks: float) -> np.ndarray:
    """One-sigma errors of the fitted (amplitude-scaled) shift, from the tiles' scores.

    The scores of the tiles scatter by the noise of their pixels, whatever its
    correlation within a tile (the smoothing correlates it), and by any misfit the
    model leaves. With few tiles that scatter is poorly known, and the error is not
    taken below what the residuals' spread gives.
    """
    variance = np.diag(_covariance(state))[:2]
    if blocks < _FEW_TILES:
        inverse = np.linalg.inv(state.normal)
        spread = float(np.mean(state.residual**2))
        variance = np.maximum(variance, np.diag(inverse)[:2] * spread)
    return np.sqrt(np.maximum(variance, 0.0))
