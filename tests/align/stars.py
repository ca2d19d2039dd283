"""Where the stars of a rendered field lie in an image, for checking aligned frames."""

from __future__ import annotations

import numpy as np

from donutguide.sim.field import Stars

__all__ = ["bright_inner", "star_positions"]


def star_positions(image: np.ndarray, near: np.ndarray, radius: int = 5) -> np.ndarray:
    """Flux-weighted centroids of ``image`` around each (x, y) of ``near``."""
    sky = np.nanmedian(image)
    rows, columns = np.mgrid[-radius : radius + 1, -radius : radius + 1]
    found = []
    for x, y in near:
        cx, cy = round(x), round(y)
        cut = image[cy - radius : cy + radius + 1, cx - radius : cx + radius + 1] - sky
        weight = np.clip(np.nan_to_num(cut), 0, None)
        total = weight.sum()
        found.append((cx + (weight * columns).sum() / total, cy + (weight * rows).sum() / total))
    return np.array(found)


def bright_inner(
    stars: Stars, shape: tuple[int, int], count: int = 25, margin: float = 40.0
) -> np.ndarray:
    """The (x, y) of the ``count`` brightest stars farther than ``margin`` from every edge."""
    points = np.column_stack([stars.x, stars.y])
    inside = (
        (points[:, 0] > margin)
        & (points[:, 0] < shape[1] - margin)
        & (points[:, 1] > margin)
        & (points[:, 1] < shape[0] - margin)
    )
    order = np.argsort(stars.flux[inside])[::-1][:count]
    return points[inside][order]
