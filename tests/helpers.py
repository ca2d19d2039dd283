"""Rendering pairs of frames with a known shift, and a star matcher of the tests' own."""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import maximum_filter

from donutguide.sim import Detector, Gaussian, random_stars, render

__all__ = ["NITES_002", "rendered_pair", "similarity_of_stars", "stars_of"]

# NITES frame 2's motion from frame 1 (px): the median of its 30 brightest stars, each cut
# out and cross-correlated alone (they range over +0.70 ... +1.0, -2.2 ... -2.5: the field
# does not move as one). The original package's published (+0.73, -2.29) is its brightest
# star's; a measurement of the field lies within ~0.15 px of the median.
NITES_002 = (0.85, -2.39)


def rendered_pair(
    shift=(0.0, 0.0),
    *,
    psf=None,
    shape=(256, 256),
    n_stars=40,
    flux=(3e3, 1e5),
    seed=0,
    detector=None,
    noise=True,
    sky=200.0,
    frame_kwargs=None,
    reference_kwargs=None,
    scale=1.0,
    margin=-20.0,
):
    """Return ``(reference, frame, stars)`` rendered with the stars moved by ``shift``."""
    rng = np.random.default_rng(seed)
    psf = psf or Gaussian(3.0)
    detector = detector or Detector(shape)
    stars = random_stars(detector.shape, n_stars, rng, flux=flux, margin=margin)
    reference = render(detector, stars, psf, rng, noise=noise, sky=sky, **(reference_kwargs or {}))
    frame = render(
        detector,
        stars.moved(*shift).scaled(scale),
        psf,
        rng,
        noise=noise,
        sky=sky,
        **(frame_kwargs or {}),
    )
    return reference, frame, stars


def run_cli(*args, **environment):
    """Run ``donutguide ARGS...`` in a subprocess, as a user would; return the result."""
    import os
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "donutguide.cli", *map(str, args)],
        capture_output=True,
        text=True,
        check=False,
        env={**os.environ, **environment},
    )


def stars_of(image: np.ndarray) -> np.ndarray:
    """Centroids (x, y) of the clear stars of a frame (the test's own finder).

    Each 7x7 box less the median of the ring of pixels around it: a sky that is not
    flat, left in, pulls every centroid toward its brighter side, the same way in
    each frame, and makes a turning field seem to turn less.
    """
    image = image.astype(float)
    level = np.median(image)
    noise = 1.4826 * np.median(np.abs(image - level))
    peaks = (image == maximum_filter(image, size=7)) & (image > level + 15 * noise)
    rows, cols = np.nonzero(peaks)
    inside = (rows >= 8) & (rows < image.shape[0] - 8) & (cols >= 8) & (cols < image.shape[1] - 8)
    found = []
    offsets = np.arange(-3, 4)
    for row, col in zip(rows[inside], cols[inside], strict=True):
        around = image[row - 7 : row + 8, col - 7 : col + 8].copy()
        around[3:12, 3:12] = np.nan  # the ring: 3 to 7 px from the peak
        box = np.clip(image[row - 3 : row + 4, col - 3 : col + 4] - np.nanmedian(around), 0, None)
        total = box.sum()
        found.append(
            (col + (box.sum(axis=0) @ offsets) / total, row + (box.sum(axis=1) @ offsets) / total)
        )
    return np.array(found)


def similarity_of_stars(first: np.ndarray, second: np.ndarray, shape, guess) -> tuple:
    """Turn (deg) and centre motion of a similarity fitted to matched star centroids."""
    cx, cy = 0.5 * (shape[1] - 1), 0.5 * (shape[0] - 1)
    rotation, shift = 0.0, np.array(guess, dtype=float)
    for _ in range(3):
        angle = math.radians(rotation)
        p = first - (cx, cy)
        predicted = np.stack(
            (
                cx + shift[0] + p[:, 0] * math.cos(angle) - p[:, 1] * math.sin(angle),
                cy + shift[1] + p[:, 0] * math.sin(angle) + p[:, 1] * math.cos(angle),
            ),
            axis=1,
        )
        distance = np.hypot(*(predicted[:, None, :] - second[None, :, :]).transpose(2, 0, 1))
        nearest = distance.argmin(axis=1)
        matched = distance[np.arange(len(first)), nearest] < 1.5
        p, q = p[matched], second[nearest[matched]] - (cx, cy)
        design = np.zeros((2 * len(p), 4))
        design[0::2] = np.stack((np.ones(len(p)), np.zeros(len(p)), p[:, 0], -p[:, 1]), axis=1)
        design[1::2] = np.stack((np.zeros(len(p)), np.ones(len(p)), p[:, 1], p[:, 0]), axis=1)
        tx, ty, a, b = np.linalg.lstsq(design, q.ravel(), rcond=None)[0]
        rotation, shift = math.degrees(math.atan2(b, a)), np.array([tx, ty])
    return rotation, shift, int(matched.sum())
