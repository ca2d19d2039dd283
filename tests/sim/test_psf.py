"""The renderer's PSFs and fields: normalised, centred where asked, and honest shifts."""

from __future__ import annotations

import numpy as np
import pytest

from donutguide.sim import Detector, Donut, Gaussian, Moffat, Stars, random_stars, render


@pytest.mark.parametrize("psf", [Gaussian(1.5), Gaussian(6.0), Moffat(3.0), Donut(40.0)])
@pytest.mark.parametrize(("dx", "dy"), [(0.0, 0.0), (0.3, -0.45), (-0.5, 0.25)])
def test_stamps_hold_unit_flux_centred_on_the_star(psf, dx, dy):
    half = int(np.ceil(psf.radius)) + 2
    stamp = psf.stamp(dx, dy, half)
    assert abs(stamp.sum() - 1.0) < 0.01
    grid = np.arange(-half, half + 1)
    centre_x = (stamp.sum(axis=0) * grid).sum() / stamp.sum()
    centre_y = (stamp.sum(axis=1) * grid).sum() / stamp.sum()
    assert abs(centre_x - dx) < 2e-3 and abs(centre_y - dy) < 2e-3


def test_a_donut_has_a_hole():
    stamp = Donut(40.0, obstruction=0.4).stamp(0.0, 0.0, 25)
    assert stamp[25, 25] < 0.1 * stamp.max()
    assert stamp[25, 25 + 15] > 0.5 * stamp.max()


def test_render_places_the_flux_and_adds_noise():
    detector = Detector((64, 64), gain=2.0, bias=100.0, read_noise=5.0)
    stars = Stars(np.array([31.3]), np.array([30.7]), np.array([1e5]))
    rng = np.random.default_rng(0)
    image = render(detector, stars, Gaussian(3.0), rng, sky=50.0).astype(float)
    electrons = (image - 100.0) * 2.0 - 50.0
    assert abs(electrons.sum() - 1e5) < 0.02 * 1e5
    _, xx = np.mgrid[0:64, 0:64]
    assert abs((electrons * xx).sum() / electrons.sum() - 31.3) < 0.1
    quiet = render(detector, stars, Gaussian(3.0), rng, sky=50.0, noise=False)
    assert np.std(image[:10, :10]) > np.std(quiet[:10, :10].astype(float))


def test_defects_are_fixed_and_cosmic_rays_are_not():
    detector = Detector((128, 128), hot_pixels=20, hot_columns=2, seed=3)
    rng = np.random.default_rng(1)
    stars = random_stars(detector.shape, 10, rng)
    a = render(detector, stars, Gaussian(2.0), rng, cosmic_rays=30).astype(float)
    b = render(detector, stars, Gaussian(2.0), rng, cosmic_rays=30).astype(float)
    hot = detector.pattern > 400
    assert np.all(a[hot] > 1000) and np.all(b[hot] > 1000)
    assert np.count_nonzero((a - b) > 500) >= 15  # the cosmic rays differ


def test_saturation_clips_at_full_well():
    detector = Detector((32, 32), full_well=30000.0)
    stars = Stars(np.array([16.0]), np.array([16.0]), np.array([1e8]))
    image = render(detector, stars, Gaussian(2.0), np.random.default_rng(2))
    assert image.max() == 30000
