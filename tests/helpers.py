"""Rendering pairs of frames with a known shift, for the tests."""

from __future__ import annotations

import numpy as np

from donutguide.sim import Detector, Gaussian, random_stars, render

__all__ = ["rendered_pair"]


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
