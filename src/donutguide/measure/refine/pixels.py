"""The 2-D refinement: the motion from the pixels near stars, at the photon limit.

The projections find the shift to a fraction of a pixel; the pixels hold several
times more information than the projections (eight times more in a sky-limited
field), and they see a field turn. The reference is cut into tiles and only those
that carry starlight are kept (`donutguide.measure.refine.tiles`). Both frames are
smoothed by a Gaussian of 1.5 to 2 px (broader for broad stars: noise in the slopes
of faint broad stars would otherwise bias the fit); the reference's smoothed tiles
and their exact slopes are made once. For each frame, only the tiles that hold
99 % of the information on each motion are used (a few bright stars carry most
of it), each is moved back by the motion the current transform gives at its
centre, and a Gauss–Newton (Lucas–Kanade) step fits the residual motion (a shift
at the frame centre and a 2x2 matrix: turn, scale, shear), the frame's
transmission, a change of seeing (the reference's Laplacian: the frame's stars
blurred or sharpened) and a sky offset in each tile. The shift alone is fitted
first; one step with the change of seeing on the same residual says whether the
seeing changed, one of the whole transform whether the field turned, and only then
is each fitted to the end. From the projections' start the shift takes one or two
steps, so a frame's tiles are moved once or twice (three or four times when the
seeing changed).

The uncertainty comes from the scatter of the tiles' contributions to the fit (a
cluster-robust sandwich, each tile's contribution scaled up by its leverage), so
it holds whatever the noise's correlation within a tile and grows when the model
misfits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from donutguide.measure.clean.projections import Projections
from donutguide.measure.clean.starlight import Patches, bad_patches, saturation, starlight
from donutguide.measure.refine.fit import FitState, TileFit
from donutguide.measure.refine.model import (
    Model,
    information,
    informative,
    noise_normals,
    signal_normals,
    with_normals,
)
from donutguide.measure.refine.tiles import (
    TILE,
    find_tiles,
    margin,
    moved,
    rms_width,
    smoothed_gradient,
    smoothed_laplacian,
)
from donutguide.measure.shift import frame_centre
from donutguide.measure.statistics import MAD_TO_SIGMA, sandwich

__all__ = ["PixelMatch", "PixelReference"]

_MAX_SMOOTHING = 2.0  # px: Gaussian sigma of the smoothing of broad stars, at most
_SMOOTHING_PER_WIDTH = 0.5  # smoothing sigma per unit of the stars' rms width
_MIN_SMOOTHING = 1.5  # px: and at least (below, sampling the kernel would alias)
_MIN_BIN = 4
_FEW_TILES = 12  # with fewer, the scatter of the tiles is not trusted alone
_VOUCHING = 2.0  # with fewer, in effect one tile: it cannot vouch for itself at all
_OUTLIER_SIGMAS = 8.0  # a tile's score this far out of the others' spread is left out
_MIN_SPAN = 0.25  # the tiles must spread over this share of the frame to fit a turn
# the motions fitted, as combinations of the 8 parameters (t_x, t_y, amplitude, m11, m12,
# m21, m22, blur): a shift, or a shift with a turn and a change of scale (m11 = m22,
# m12 = -m21); each with the frame's transmission and its change of seeing
_SHIFT = np.eye(8)[:, :3]
_TURN = np.zeros((8, 2))
_TURN[[3, 6], 0] = 1.0
_TURN[[5, 4], 1] = [1.0, -1.0]
_SIMILARITY = np.hstack((_SHIFT, _TURN))
_BLUR = np.eye(8)[:, 7:]  # the frame's stars blurred (or sharpened) from the reference's
_TURN_SIGMAS = 5.0  # a turn and scale change kept when this many sigmas from none (jointly)
_BLUR_SIGMAS = 5.0  # and a change of seeing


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
    vouched : bool
        Whether more than one tile carries the motion in effect; one alone
        (a small frame, one star) cannot show its own misfit (a star that came in at
        its edge), and another measurement must confirm it.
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
    vouched: bool = True
    plain: tuple[float, float] = (math.nan, math.nan)

    @property
    def turned(self) -> bool:
        """Whether a turn or a change of scale was measured (not the plain shift alone)."""
        return (self.rotation, self.scale) != (0.0, 1.0)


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
        self._model: Model | None = None
        self._subset: tuple | None = None  # the last `subset` made: key, model, normals
        self._chosen: tuple | None = None  # the last `chosen`: key, tiles
        if tile < _MIN_BIN or not noise > 0:
            return
        clean = starlight(reference)
        rows, cols = find_tiles(clean[start:-start, start:-start], noise, tile)
        if rows.size == 0:
            return
        rows, cols = start + rows * tile, start + cols * tile  # top-left corners
        cores = Patches(rows, cols, tile).of(clean)
        self.smoothing = float(
            np.clip(_SMOOTHING_PER_WIDTH * rms_width(cores, noise), _MIN_SMOOTHING, _MAX_SMOOTHING)
        )
        edge = margin(self.smoothing)
        patches = Patches(rows - edge, cols - edge, tile + 2 * edge)
        # a clipped star in a tile's margin spreads its light into the tile when smoothed
        inside = patches.of(clean).max(axis=(1, 2)) < saturation(reference)
        if not inside.any():
            return
        self.patches = patches.subset(inside)
        bad = bad_patches(reference, Patches(rows[inside], cols[inside], tile))
        self._model = self._fit_model(self.patches.of(clean), bad)
        self.information = information(self._model, _SIMILARITY)

    def _fit_model(self, patches: np.ndarray, bad: np.ndarray | None) -> Model:
        """Smoothed reference tiles, their slopes, where they lie; the normal matrices."""
        edge = margin(self.smoothing)
        base = moved(patches, 0.0, 0.0, self.smoothing)
        gx, gy = smoothed_gradient(patches, self.smoothing)
        curvature = smoothed_laplacian(patches, self.smoothing)
        curvature_x, curvature_y = smoothed_laplacian(patches, self.smoothing, slopes=True)
        values = base, gx, gy, curvature, curvature_x, curvature_y
        if bad is not None:
            values = tuple(a * ~bad for a in values)
        length = 0.5 * max(self.shape)
        half = 0.5 * (self.tile - 1)
        centre_x, centre_y = frame_centre(self.shape)
        u = (self.patches.cols + edge + half - centre_x) / length
        v = (self.patches.rows + edge + half - centre_y) / length
        local = (np.arange(self.tile) - half) / length
        model = Model(*values, u, v, local, np.empty(0), length)
        noise = noise_normals(model, self.patches.rows.size, self.noise, self.smoothing)
        return with_normals(model, noise)

    def refine(self, frame: Projections, start) -> PixelMatch | None:
        """Refine ``start`` (x, y) on the pixels of ``frame``; None where it cannot.

        Tiles whose contribution stands far out of the others' (a saturated or
        variable star, a satellite trail, a star that is not in the reference)
        are left out and the fit is made again without them.
        """
        x, y = float(start[0]), float(start[1])
        if self._model is None or not (np.isfinite(x) and np.isfinite(y)):
            return None
        theta = np.array([x, y, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        fit = TileFit(self, frame, theta)
        theta[2] = fit.transmission(theta)
        state = fit.run(theta, _SHIFT)
        state = _widened(fit, state, _BLUR, _BLUR_SIGMAS)  # did the seeing change?
        plain = (math.nan, math.nan) if state is None else tuple(map(float, state.theta[:2]))
        if self._spread() >= _MIN_SPAN:
            state = _widened(fit, state, _TURN, _TURN_SIGMAS)  # did the field turn?
        if state is not None:
            outliers = _outliers(state, self._model.normals[state.tiles])
            if outliers.any():
                fit.drop(state.tiles[outliers])
                state = fit.run(state.at, state.basis)
        if state is None:
            return None
        return replace(_match(state, self._model, fit.jacobian(state)), plain=plain)

    def chosen(self, candidates: np.ndarray) -> np.ndarray:
        """The `informative` tiles among ``candidates`` (booleans over all tiles); the last
        answer is kept (most frames of a night have the same tiles within the frame)."""
        key = candidates.tobytes()
        if self._chosen is None or self._chosen[0] != key:
            self._chosen = (key, informative(self.information, candidates))
        return self._chosen[1]

    def subset(self, tiles: np.ndarray) -> tuple[Model, tuple]:
        """The model of ``tiles`` and its `signal_normals`; the last made is kept (most
        frames of a night use the same tiles)."""
        key = tiles.tobytes()
        if self._subset is None or self._subset[0] != key:
            model = self._model.subset(tiles)
            self._subset = (key, model, signal_normals(model))
        return self._subset[1], self._subset[2]

    def _spread(self) -> float:
        """How far the tiles spread across the frame (0 to ~1)."""
        model = self._model
        return float(max(np.ptp(model.u), np.ptp(model.v)) / 2.0)


def _outliers(state: FitState, normals: np.ndarray) -> np.ndarray:
    """Tiles whose scores, in units of their own spread, stand far out of the rest."""
    basis = state.basis
    own = np.diagonal(basis.T @ normals @ basis, axis1=1, axis2=2)
    z = np.abs(state.scores / np.sqrt(np.maximum(own, 1e-300)))
    spread = MAD_TO_SIGMA * np.median(z, axis=0)
    return np.any(z > _OUTLIER_SIGMAS * np.maximum(spread, 1e-300), axis=1)


def _match(state: FitState, model: Model, jacobian: np.ndarray) -> PixelMatch:
    """The result of a fit, in pixels and degrees (``jacobian``: see `TileFit.jacobian`)."""
    theta = state.theta
    amplitude = theta[2]
    effective = _effective_tiles(state, model.normals)
    sigma = _sandwich(state, effective, jacobian) / abs(amplitude)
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
        vouched=effective >= _VOUCHING,
        converged=state.converged,
    )


def _widened(fit: TileFit, state: FitState | None, extra: np.ndarray, sigmas: float):
    """``state``, or the fit with the combinations ``extra`` added where they are needed.

    A first step on the last residual says whether they stand clearly apart from none;
    only then is the wider fit taken to its end, and kept if they still do.
    """
    if state is None:
        return None
    basis = np.hstack((state.basis, extra))
    wider = fit.run(state.at, basis, steps=1)
    if wider is not None and not wider.converged and _needed(wider, extra, sigmas):
        wider = fit.run(wider.theta, basis)
    return wider if wider is not None and _needed(wider, extra, sigmas) else state


def _needed(state: FitState, extra: np.ndarray, sigmas: float) -> bool:
    """Whether the fitted combinations ``extra`` (the basis's last) stand ``sigmas`` from none.

    The bar is high: with the few bright stars that carry most fields' light, the
    tiles' scatter says only roughly how well a turn is known (a field that did not
    turn gives up to ~3 sigmas; turns of 0.05 degrees or more, tens to hundreds).
    """
    count = extra.shape[1]
    covariance = _covariance(state)[-count:, -count:]
    # as fitted: the combinations' coefficients, scaled by the amplitude
    change = (extra.T @ state.theta) / np.sum(extra**2, axis=0) * state.theta[2]
    try:
        distance = float(change @ np.linalg.solve(covariance, change))
    except np.linalg.LinAlgError:
        return False
    return distance > sigmas**2


def _covariance(state: FitState, jacobian: np.ndarray | None = None) -> np.ndarray:
    """Sandwich covariance of the fitted combinations (amplitude-scaled), from the tiles'
    scores (each tile a block).

    Each tile's score is scaled up by its leverage (`statistics.sandwich`), or the few
    bright stars that carry most fields' light would be trusted too much.
    """
    inverse = np.linalg.inv(state.normal)
    leverage = None
    if state.normals is not None:
        leverage = np.einsum("tij,ji->ti", state.normals, inverse)  # diagonals of each product
    if jacobian is not None:
        inverse = np.linalg.inv(jacobian)
    free = state.scores.shape[1]
    return sandwich(inverse, state.scores, free, leverage=leverage, centred=True)


def _effective_tiles(state: FitState, normals: np.ndarray) -> float:
    """How many tiles carry the shift's information, in effect (Kish's number)."""
    information = normals[state.tiles, 0, 0] + normals[state.tiles, 1, 1]
    total = float(information.sum())
    return total**2 / float(np.sum(information**2)) if total > 0 else 0.0


def _sandwich(state: FitState, effective: float, jacobian: np.ndarray) -> np.ndarray:
    """One-sigma errors of the fitted (amplitude-scaled) shift, from the tiles' scores.

    The scores of the tiles scatter by the noise of their pixels, whatever its
    correlation within a tile (the smoothing correlates it), and by any misfit the
    model leaves. With few tiles that scatter is poorly known, and the error is not
    taken below what the residuals' spread gives (through ``jacobian``, as the
    scatter is: the frame's stars blurred move the residual less than the normal
    matrix says).
    """
    variance = np.diag(_covariance(state, jacobian))[:2]
    if effective < _FEW_TILES:
        inverse = np.linalg.inv(jacobian)  # the least-squares error, sandwiched as above
        spread = float(np.mean(state.residual**2))
        floor = np.diag(inverse @ state.normal @ inverse.T)[:2] * spread
        variance = np.maximum(variance, floor)
    return np.sqrt(np.maximum(variance, 0.0))
