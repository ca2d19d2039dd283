"""The coarse match by stars: each frame's stars found, and the motion most of them share.

For sparse faint fields (a few tens of stars near the noise, as in narrow-band
frames) the projections hold little more than noise and their strips cannot say
whether the frames line up. The stars themselves can: each frame's brightest
stars are found (the cleaned frame smoothed by a Gaussian about as wide as a
star, its local maxima above the noise), every pair of a reference star and a
frame star proposes a motion, and the motion that the most pairs propose within
`_PAIRED` px wins. How many pairs would agree by chance is known from the number
of stars and the sky they may move over; a match must stand far above it.
The turn comes first, from pairs of stars as far apart in both frames; then the
shift, then a similarity fitted to the stars matched: any turn, a meridian flip's
180 degrees included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter, maximum_filter

from donutguide.measure.arrays import nonzero

__all__ = ["StarList", "StarMatch", "find_stars", "match_stars"]

_SMOOTHING = 1.2  # px: the Gaussian that sums a star's light (FWHM ~3 px stars)
_THRESHOLD = 5.0  # a star's smoothed peak stands this many smoothed-noise sigmas out
_NEIGHBOURS = 7  # px: the box in which a star's peak is the highest
_MOST = 40  # brightest stars kept in each frame
_EDGE = 4  # px: peaks this near an edge are left out (cut stars)
_PAIRED = 1.5  # px: pairs proposing motions this close agree
_FEWEST = 5  # stars that must agree, at least
_ABOVE_CHANCE = 6.0  # and this many Poisson sigmas above the pairs agreeing by chance
_SHARE = 0.5  # of the fewer stars of the two frames, at least this share must be matched
_ACROSS = 3.0  # px: the matched stars must spread this far across their narrowest direction
_LONG = 30.0  # px: pairs of stars at least this far apart tell the turn
_TURN_BIN = math.radians(0.5)  # the turn's votes are counted in bins this wide
_FEW_ABOVE = 64  # pixels above the threshold are few when fewer than this share of the frame


@dataclass(frozen=True)
class StarList:
    """Stars of one frame, brightest first: positions (x = column, y = row) and peaks."""

    x: np.ndarray
    y: np.ndarray
    peak: np.ndarray

    @property
    def count(self) -> int:
        """How many stars."""
        return int(self.x.size)


@dataclass(frozen=True)
class StarMatch:
    """The motion most star pairs share.

    Attributes
    ----------
    x, y : float
        The motion (frame star less reference star), the mean over the pairs matched.
    matched : int
        Pairs matched one to one.
    chance : float
        Pairs expected to agree as well by chance (stars of unrelated fields).
    flux_ratio : float
        Median of the frame's star peaks over the reference's, over the pairs matched.
    spread : float
        RMS scatter of the pairs' places about the fitted motion (px, worse axis).
    rotation : float
        Degrees the stars turned about the frame centre, from +x toward +y.
    scale : float
        Star separations in the frame over the reference's.
    turn_sigma : float
        One-sigma uncertainty of the rotation in radians (and of the scale, relative).
    """

    x: float
    y: float
    matched: int
    chance: float
    flux_ratio: float
    spread: float
    rotation: float = 0.0
    scale: float = 1.0
    turn_sigma: float = 0.0

    @property
    def matrix(self) -> np.ndarray:
        """The linear part: a star at ``p`` moves to ``c + (x, y) + matrix @ (p - c)``."""
        along = self.scale * np.exp(1j * math.radians(self.rotation))  # where +x goes
        return np.array([[along.real, -along.imag], [along.imag, along.real]])

    @property
    def significance(self) -> float:
        """Pairs matched above chance in Poisson sigmas of chance."""
        return (self.matched - self.chance) / math.sqrt(self.chance + 1.0)


def find_stars(clean: np.ndarray, noise: float) -> StarList:
    """The brightest star-like peaks of the cleaned frame ``clean`` (sky and pattern out).

    ``noise`` is one pixel's noise. Peaks are the local maxima of the frame smoothed
    by a Gaussian of `_SMOOTHING` px standing `_THRESHOLD` sigmas of the smoothed
    noise above zero; their places are refined by a parabola through the smoothed
    values on each side.
    """
    if not noise > 0 or min(clean.shape) < 2 * _EDGE + 3:
        return StarList(np.empty(0), np.empty(0), np.empty(0))
    smooth = gaussian_filter(clean, _SMOOTHING, mode="nearest")
    level = _THRESHOLD * noise / (math.sqrt(4.0 * math.pi) * _SMOOTHING)
    rows, cols = _local_maxima(smooth, level)
    height = smooth[rows, cols]
    keep = np.argsort(height)[::-1][:_MOST]
    rows, cols, height = rows[keep], cols[keep], height[keep]
    return StarList(
        cols + _vertex(smooth[rows, cols - 1], height, smooth[rows, cols + 1]),
        rows + _vertex(smooth[rows - 1, cols], height, smooth[rows + 1, cols]),
        height,
    )


def _local_maxima(smooth: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the pixels above ``level``, `_EDGE` px or more from the edges,
    that are the highest of the `_NEIGHBOURS` px box about them.

    Only the pixels above ``level`` are looked at when they are few (a faint field:
    a few thousand, where the box's maximum over the whole frame would cost a hundred
    sums over it); the box lies within the frame, so the answer is the same.
    """
    inner = smooth[_EDGE:-_EDGE, _EDGE:-_EDGE]
    above = inner > level
    rows, cols = nonzero(above)
    rows, cols = rows + _EDGE, cols + _EDGE
    if rows.size > smooth.size // _FEW_ABOVE:
        highest = maximum_filter(smooth, _NEIGHBOURS)[_EDGE:-_EDGE, _EDGE:-_EDGE]
        rows, cols = nonzero(above & (inner == highest))
        return rows + _EDGE, cols + _EDGE
    box = np.arange(_NEIGHBOURS) - _NEIGHBOURS // 2
    boxes = smooth[(rows[:, None] + box)[:, :, None], (cols[:, None] + box)[:, None, :]]
    highest = boxes.reshape(rows.size, _NEIGHBOURS**2).max(axis=1, initial=-np.inf)
    peak = smooth[rows, cols] == highest
    return rows[peak], cols[peak]


def _vertex(before: np.ndarray, at: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Sub-pixel place of a parabola's top through three values (within half a pixel)."""
    curve = before - 2.0 * at + after
    with np.errstate(divide="ignore", invalid="ignore"):
        offset = np.where(curve < 0, 0.5 * (before - after) / curve, 0.0)
    return np.clip(offset, -0.5, 0.5)


def match_stars(
    reference: StarList, frame: StarList, shape: tuple[int, int], reach: float
) -> StarMatch | None:
    """The motion most pairs of stars share, turn and change of scale fitted, or None.

    The turn is found first (`_turn`): the directions of pairs of stars of equal
    separation in both frames, up to half a turn. The reference's stars turned by it
    (and by it and half a turn: the one that matches more pairs is kept), the shift
    within ``reach`` px per axis that the most pairs propose wins; a similarity
    (shift, turn, scale) is fitted to the pairs it matches one to one, and the
    pairs matched again by it. None when fewer than `_FEWEST` pairs agree, or not
    `_ABOVE_CHANCE` Poisson sigmas more than unrelated fields of as many stars would give,
    or less than `_SHARE` of the stars, or the stars matched lie along one line.
    """
    if reference.count < _FEWEST or frame.count < _FEWEST:
        return None
    height, width = shape
    centre = np.array([(width - 1) / 2, (height - 1) / 2])
    p = np.stack((reference.x, reference.y), axis=1) - centre
    q = np.stack((frame.x, frame.y), axis=1) - centre
    turn = _turn(p, q)
    pairs = None  # a pair's direction tells the turn only up to half a turn: both are tried
    for each in (turn, turn + math.pi):
        cos, sin = math.cos(each), math.sin(each)
        found = _shared_motion(p @ np.array([[cos, sin], [-sin, cos]]), q, reach)
        if found is not None and (pairs is None or len(found[0]) > len(pairs[0])):
            pairs = found
    if pairs is None:
        return None
    sky = (2.0 * min(reach, width) + 1.0) * (2.0 * min(reach, height) + 1.0)
    chance = reference.count * frame.count * (2.0 * _PAIRED) ** 2 / sky
    if len(pairs[0]) < max(_FEWEST, chance + _ABOVE_CHANCE * math.sqrt(chance + 1.0)):
        return None
    for _ in range(2):  # fit, then match again with the fit (stars far out join)
        matrix, offset = _similarity(p[pairs[0]], q[pairs[1]])
        moved = p @ matrix.T + offset
        pairs = _one_to_one(q[None, :, 0] - moved[:, None, 0], q[None, :, 1] - moved[:, None, 1])
    i, j = pairs
    if i.size < max(_FEWEST, _SHARE * min(len(p), len(q))) or _narrowest(p[i]) < _ACROSS:
        # too few of the stars (a cluster's core lines up by chance far more often than
        # scattered stars), or stars along one line only: a mirror's motion
        return None
    matrix, offset = _similarity(p[i], q[j])
    residual = q[j] - (p[i] @ matrix.T + offset)
    spread = float(np.sqrt(np.mean(residual**2, axis=0)).max())
    lever = float(np.sqrt(np.mean(np.sum((p[i] - p[i].mean(axis=0)) ** 2, axis=1))))
    return StarMatch(
        float(offset[0]),
        float(offset[1]),
        int(i.size),
        chance,
        float(np.median(frame.peak[j] / reference.peak[i])),
        spread,
        math.degrees(math.atan2(matrix[1, 0], matrix[0, 0])),
        float(np.hypot(matrix[0, 0], matrix[1, 0])),
        spread / max(lever, 1.0) / math.sqrt(i.size),
    )


def _narrowest(places: np.ndarray) -> float:
    """RMS spread of ``places`` (n, 2) across their narrowest direction (px)."""
    centred = places - places.mean(axis=0)
    return float(np.sqrt(max(np.linalg.eigvalsh(centred.T @ centred / len(places))[0], 0.0)))


def _turn(p: np.ndarray, q: np.ndarray) -> float:
    """The turn (radians) that most pairs of stars of equal separation in both frames share.

    Each frame's pairs (both ways round) longer than `_LONG` px; a pair of the
    reference and one of the frame whose lengths agree within `_PAIRED` px votes
    for the difference of their directions, in bins of `_TURN_BIN` radians.
    """
    lengths, angles = [], []
    for stars in (p, q):
        d = stars[None, :, :] - stars[:, None, :]
        d = d[~np.eye(len(stars), dtype=bool)]
        length = np.hypot(d[:, 0], d[:, 1])
        long = length > _LONG
        lengths.append(length[long])
        angles.append(np.arctan2(d[long, 1], d[long, 0]))
    if not (lengths[0].size and lengths[1].size):
        return 0.0
    order = np.argsort(lengths[1])
    sorted_lengths, sorted_angles = lengths[1][order], angles[1][order]
    first, other = _near_in_sorted(sorted_lengths, lengths[0], "left")
    if not first.size:
        return 0.0
    turns = np.mod(sorted_angles[other] - angles[0][first], 2 * math.pi)
    bins = round(2 * math.pi / _TURN_BIN)
    votes = np.bincount((turns / _TURN_BIN).astype(np.int64) % bins, minlength=bins)
    votes = votes + np.roll(votes, 1) + np.roll(votes, -1)
    best = (int(np.argmax(votes)) + 0.5) * _TURN_BIN
    near = np.abs(np.angle(np.exp(1j * (turns - best)))) <= 1.5 * _TURN_BIN
    return float(np.angle(np.mean(np.exp(1j * turns[near]))))


def _shared_motion(p: np.ndarray, q: np.ndarray, reach: float):
    """Pairs (one to one) sharing the shift (within ``reach``) most pairs of p and q propose."""
    dx = q[None, :, 0] - p[:, None, 0]  # (reference, frame)
    dy = q[None, :, 1] - p[:, None, 1]
    near = (np.abs(dx) <= reach) & (np.abs(dy) <= reach)
    motions = np.stack((dx[near], dy[near]), axis=1)
    if motions.shape[0] < _FEWEST:
        return None
    best = motions[int(np.argmax(_agreeing(motions)))]
    return _one_to_one(dx - best[0], dy - best[1])


def _agreeing(motions: np.ndarray) -> np.ndarray:
    """For each motion (n, 2), how many of them lie within `_PAIRED` px of it on both axes.

    The motions sorted along x, each is compared only with those within `_PAIRED` px
    of it along x (a few of the n, not all n).
    """
    order = np.argsort(motions[:, 0], kind="stable")
    along, across = motions[order, 0], motions[order, 1]
    first, other = _near_in_sorted(along, along, "right")
    near = np.abs(across[other] - across[first]) <= _PAIRED
    near &= np.abs(along[other] - along[first]) <= _PAIRED
    agreeing = np.empty(along.size, dtype=np.int64)
    agreeing[order] = np.bincount(first[near], minlength=along.size)
    return agreeing


def _near_in_sorted(sorted_values: np.ndarray, values: np.ndarray, upper: str):
    """Every pair ``(i, k)`` with ``sorted_values[k]`` within `_PAIRED` of ``values[i]``.

    ``upper`` is the side (``"left"``: the bound left out, ``"right"``: kept) of
    ``np.searchsorted`` for the upper bound. Returns the two index arrays.
    """
    low = np.searchsorted(sorted_values, values - _PAIRED)
    high = np.searchsorted(sorted_values, values + _PAIRED, side=upper)
    counts = high - low
    first = np.repeat(np.arange(values.size), counts)
    inside = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    return first, low[first] + inside


def _similarity(p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares turn and scale ``M`` and offset ``t`` with ``q ~ M p + t``."""
    mp, mq = p.mean(axis=0), q.mean(axis=0)
    a, b = p - mp, q - mq
    norm = max(float(np.sum(a**2)), 1e-300)
    c = float(np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])) / norm
    s = float(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])) / norm
    matrix = np.array([[c, -s], [s, c]])
    return matrix, mq - matrix @ mp


def _one_to_one(dx: np.ndarray, dy: np.ndarray):
    """Pairs (reference index, frame index) whose residual motion (``dx``, ``dy``) lies
    within `_PAIRED` px, each star in one pair at most (the nearest first)."""
    off = np.maximum(np.abs(dx), np.abs(dy))
    i, j = nonzero(off <= _PAIRED)
    order = np.argsort(off[i, j])
    used_i, used_j, kept_i, kept_j = set(), set(), [], []
    for k in order:
        a, b = int(i[k]), int(j[k])
        if a in used_i or b in used_j:
            continue
        used_i.add(a)
        used_j.add(b)
        kept_i.append(a)
        kept_j.append(b)
    return np.array(kept_i, dtype=np.int64), np.array(kept_j, dtype=np.int64)
