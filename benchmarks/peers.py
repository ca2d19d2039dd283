"""Peers measured beside donutguide: astroalign, and a star-matching similarity fit on sep.

Each peer is ``measure(reference, frame) -> (x, y, rotation_degrees)`` in donutguide's
convention (star motion at the frame centre), or None where it is not installed; it
raises where it finds no answer.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["astroalign_peer", "sep_peer"]

_BRIGHTEST = 40  # stars kept per frame
_PAIRED = 1.5  # px: motions this close agree


def _at_centre(matrix: np.ndarray, offset: np.ndarray, shape) -> tuple[float, float, float]:
    """(x, y, rotation) at the frame centre of the map q = matrix p + offset."""
    centre = np.array([(shape[1] - 1) / 2, (shape[0] - 1) / 2])
    moved = matrix @ centre + offset - centre
    return float(moved[0]), float(moved[1]), math.degrees(math.atan2(matrix[1, 0], matrix[0, 0]))


def astroalign_peer():
    """astroalign's ``find_transform`` (a similarity from triangles of stars), or None."""
    try:
        import astroalign
    except ImportError:
        return None

    def measure(reference, frame):
        transform, _ = astroalign.find_transform(
            reference.astype(np.float64), frame.astype(np.float64)
        )
        matrix = transform.params[:2, :2]
        return _at_centre(matrix, transform.params[:2, 2], reference.shape)

    return measure


def _sep_stars(image: np.ndarray):
    import sep

    data = np.ascontiguousarray(image, dtype=np.float64)
    background = sep.Background(data)
    data = data - background.back()
    found = sep.extract(data, 5.0, err=background.globalrms, minarea=5)
    found = found[np.argsort(found["flux"])[::-1][:_BRIGHTEST]]
    x, y, _ = sep.winpos(data, found["x"], found["y"], np.full(found.size, 1.3))
    return np.stack((x, y), axis=1)


def _similarity(p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rotation and scale M and offset t with q ~ M p + t (Umeyama)."""
    mp, mq = p.mean(axis=0), q.mean(axis=0)
    a, b = p - mp, q - mq
    u, s, vt = np.linalg.svd(b.T @ a)
    d = np.diag([1.0, np.sign(np.linalg.det(u @ vt))])
    rotation = u @ d @ vt
    scale = float(np.trace(np.diag(s) @ d) / np.sum(a**2))
    matrix = scale * rotation
    return matrix, mq - matrix @ mp


def sep_peer():
    """Stars found by sep, matched by the motion most pairs share, a similarity fitted."""
    try:
        import sep  # noqa: F401
    except ImportError:
        return None

    def measure(reference, frame):
        p, q = _sep_stars(reference), _sep_stars(frame)
        motions = (q[None, :, :] - p[:, None, :]).reshape(-1, 2)
        apart = np.abs(motions[:, None, :] - motions[None, :, :]).max(axis=2)
        best = motions[int(np.argmax((apart <= _PAIRED).sum(axis=1)))]
        off = np.abs(q[None, :, :] - p[:, None, :] - best).max(axis=2)
        i, j = np.nonzero(off <= _PAIRED)
        if i.size < 3:
            msg = "fewer than 3 stars matched"
            raise ValueError(msg)
        matrix, offset = _similarity(p[i], q[j])
        return _at_centre(matrix, offset, reference.shape)

    return measure
