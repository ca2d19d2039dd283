"""Accuracy against rendered truth: stars drawn at shifted positions, never interpolated."""

from __future__ import annotations

import numpy as np
import pytest

from donutguide import Reference
from donutguide.sim import Detector, Donut, Gaussian, Moffat, Stars, render
from tests.helpers import rendered_pair

PSFS = {
    "fwhm1.5": Gaussian(1.5),
    "fwhm3": Gaussian(3.0),
    "fwhm8": Gaussian(8.0),
    "moffat4": Moffat(4.0),
    "donut40": Donut(40.0, obstruction=0.4, softness=1.5),
}


@pytest.fixture(scope="module")
def noise_free_pairs():
    """Each PSF's six noise-free pairs, rendered once for both refinements."""
    rendered = {}

    def pairs(name):
        if name not in rendered:
            psf = PSFS[name]
            sparse = name == "donut40"
            detector = Detector((512, 512), dtype=np.float64, full_well=1e12)
            rendered[name] = []
            for k, fraction in enumerate(np.linspace(0.0, 0.9, 6)):
                shift = (3.0 + fraction, -7.0 - fraction)
                reference, frame, _ = rendered_pair(
                    shift,
                    psf=psf,
                    detector=detector,
                    noise=False,
                    n_stars=25 if sparse else 60,
                    flux=(1e4, 1e6),
                    seed=k,
                    margin=psf.radius + 10,
                )
                reference.flags.writeable = frame.flags.writeable = False  # shared: kept as made
                rendered[name].append((shift, reference, frame))
        return rendered[name]

    return pairs


@pytest.mark.parametrize("refine", ["projections", "pixels"])
@pytest.mark.parametrize("name", list(PSFS))
def test_noise_free_systematic_error_is_below_five_thousandths(noise_free_pairs, name, refine):
    """The estimator itself, with every star inside both frames (the pixels: 0.002 at 1.5 px)."""
    limit = 0.002 if (refine, name) == ("pixels", "fwhm1.5") else 0.005
    errors = []
    for shift, reference, frame in noise_free_pairs(name):
        measured = Reference(reference, refine=refine).measure(frame)
        errors.append((measured.x - shift[0], measured.y - shift[1]))
    assert np.max(np.abs(errors)) <= limit, errors


@pytest.mark.parametrize("name", ["fwhm1.5", "fwhm3", "fwhm8", "donut40"])
@pytest.mark.parametrize(
    "shift", [(0.0, 0.0), (5.0, -3.0), (0.37, 0.81), (-12.62, 17.25), (39.5, -38.3)]
)
def test_recovers_shift_within_its_uncertainty(name, shift):
    psf = PSFS[name]
    shape = (512, 512) if name == "donut40" else (384, 384)
    donut = name == "donut40"  # defocused observations are of bright stars
    reference, frame, _ = rendered_pair(
        shift,
        psf=psf,
        shape=shape,
        n_stars=20 if donut else 50,
        flux=(2e5, 5e6) if donut else (2e4, 5e5),
        seed=7,
    )
    measured = Reference(reference).measure(frame)
    assert measured.ok, measured.reason
    assert abs(measured.x - shift[0]) < 4 * measured.sigma_x + 0.01
    assert abs(measured.y - shift[1]) < 4 * measured.sigma_y + 0.01
    assert measured.sigma_x < 0.05 and measured.sigma_y < 0.05


@pytest.mark.parametrize("flux", [(300.0, 3e3), (3e3, 3e4), (3e4, 3e5)])
def test_uncertainty_tracks_the_scatter_over_many_noise_draws(flux):
    shift = (2.3, -1.6)
    errors, sigmas = [], []
    for seed in range(12):
        reference, frame, _ = rendered_pair(
            shift, flux=flux, n_stars=40, seed=100 + seed, margin=12.0
        )
        measured = Reference(reference).measure(frame)
        if np.isfinite(measured.x) and np.isfinite(measured.y):
            errors.append((measured.x - shift[0], measured.y - shift[1]))
            sigmas.append((measured.sigma_x, measured.sigma_y))
        else:
            assert not measured.ok  # a shift that could not be found is never trusted
    assert len(errors) >= 8
    scatter = np.sqrt(np.mean(np.square(errors), axis=0))
    predicted = np.mean(sigmas, axis=0)
    assert np.all(scatter < 2.0 * predicted + 0.002), (scatter, predicted)
    assert np.all(scatter > 0.3 * predicted), (scatter, predicted)


def test_fainter_stars_give_larger_uncertainty():
    bright = Reference(rendered_pair((1.0, 1.0), flux=(3e4, 3e5))[0])
    faint_pair = rendered_pair((1.0, 1.0), flux=(1e3, 1e4))
    bright_shift = bright.measure(rendered_pair((1.0, 1.0), flux=(3e4, 3e5))[1])
    faint_shift = Reference(faint_pair[0]).measure(faint_pair[1])
    assert faint_shift.sigma_x > 3 * bright_shift.sigma_x


@pytest.mark.parametrize("name", ["fwhm1.5", "fwhm3"])
def test_stars_crossing_the_edges_cost_at_most_a_few_hundredths(name):
    """Stars that enter or leave the frame are the one error no estimator avoids."""
    detector = Detector((512, 512), dtype=np.float64, full_well=1e12)
    errors = []
    for k in range(4):
        shift = (3.3 + 0.2 * k, -7.1 - 0.2 * k)
        reference, frame, _ = rendered_pair(
            shift,
            psf=PSFS[name],
            detector=detector,
            noise=False,
            n_stars=60,
            flux=(1e4, 1e6),
            seed=k,
            margin=-20.0,
        )
        measured = Reference(reference).measure(frame)
        errors.append((measured.x - shift[0], measured.y - shift[1]))
    assert np.max(np.abs(errors)) <= 0.02, errors


def test_sky_level_and_gradient_do_not_bias_the_shift():
    shift = (1.25, -0.75)
    plain = rendered_pair(shift, seed=3)
    measured_plain = Reference(plain[0]).measure(plain[1])
    reference, frame, _ = rendered_pair(
        shift,
        seed=3,
        sky=2000.0,
        reference_kwargs={"gradient": (2.0, -1.0)},
        frame_kwargs={"gradient": (-3.0, 4.0)},
    )
    measured = Reference(reference).measure(frame)
    assert measured.ok, measured.reason
    assert abs(measured.x - shift[0]) < 4 * measured.sigma_x + 0.005
    assert abs(measured.y - shift[1]) < 4 * measured.sigma_y + 0.005
    assert abs(measured.x - measured_plain.x) < 0.02


def test_large_shift_with_little_overlap_is_found():
    shift = (-150.0, 60.0)
    reference, frame, _ = rendered_pair(shift, shape=(400, 500), n_stars=150, seed=11)
    measured = Reference(reference).measure(frame)
    assert measured.ok, measured.reason
    assert abs(measured.x - shift[0]) < 0.05
    assert abs(measured.y - shift[1]) < 0.05


def test_the_projections_uncertainty_holds_in_a_crowded_field():
    """A crowded field's projections err by several times what their noise gives (every
    star correlates with its neighbours too): the strips of ``refine="projections"``
    leave most of that out, and its sigma holds what is left."""
    rng = np.random.default_rng(11)
    shape = (512, 512)
    detector = Detector(shape, read_noise=10.0, seed=1)
    n = int(1.4e-3 * (shape[0] + 40) * (shape[1] + 40))  # the benchmark's 1500 on 1024²
    low, high = np.log(3e3), np.log(3e5)
    stars = Stars(
        rng.uniform(-20, shape[1] + 20, n),
        rng.uniform(-20, shape[0] + 20, n),
        np.exp(rng.uniform(low, high, n)),
    )
    psf = Gaussian(9.0)
    reference = Reference(render(detector, stars, psf, rng, sky=1000.0), refine="projections")
    errors, sigmas = [], []
    for shift in rng.uniform(-15, 15, (10, 2)):
        measured = reference.measure(render(detector, stars.moved(*shift), psf, rng, sky=1000.0))
        assert measured.ok, measured.reason
        errors.append((measured.x - shift[0], measured.y - shift[1]))
        sigmas.append((measured.sigma_x, measured.sigma_y))
    ratio = np.sqrt(np.mean(np.square(errors), axis=0)) / np.sqrt(
        np.mean(np.square(sigmas), axis=0)
    )
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio
    # the strips' answer replaces the projections' where more precise, or where they lie
    # clearly off it (0.05-0.15 px here): 0.011 and 0.012 px RMS (0.011, 0.028 without)
    assert np.max(np.sqrt(np.mean(np.square(errors), axis=0))) < 0.02, errors


def test_broad_donuts_too_imprecise_for_the_projections_are_measured_on_the_pixels():
    """``refine="projections"`` on sky-limited 40 px donuts: the projections alone know
    the shift to ~0.2 px; the pixels' answer, trusted, is taken, as the default takes it."""
    rng = np.random.default_rng(4)
    shape, n = (512, 512), 12
    detector = Detector(shape, read_noise=10.0, seed=1)
    stars = Stars(
        rng.uniform(30, 482, n), rng.uniform(30, 482, n), np.exp(rng.uniform(10.3, 12.6, n))
    )
    psf, shift = Donut(40.0, softness=1.5), (3.4, -2.2)
    reference = render(detector, stars, psf, rng, sky=1000.0)
    frame = render(detector, stars.moved(*shift), psf, rng, sky=1000.0)
    measured = Reference(reference, refine="projections").measure(frame)
    assert measured.ok, measured.reason
    assert measured == Reference(reference).measure(frame)
    assert max(measured.sigma_x, measured.sigma_y) < 0.05
    assert abs(measured.x - shift[0]) < 0.1 and abs(measured.y - shift[1]) < 0.1
