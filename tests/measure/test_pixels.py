"""The 2-D refinement on the pixels (``refine="pixels"``): precision, uncertainty, turns."""

from __future__ import annotations

import math

import numpy as np
import pytest
from astropy.io import fits
from benchmarks.common import cramer_rao

from donutguide import InputError, Reference, measure_shift
from donutguide.sim import Detector, Donut, Gaussian, Stars, render
from tests.helpers import similarity_of_stars, stars_of

SKY = 1000.0


def _field(shape, n, rng, flux=(3e3, 3e5)) -> Stars:
    height, width = shape
    return Stars(
        rng.uniform(-20, width + 19, n),
        rng.uniform(-20, height + 19, n),
        np.exp(rng.uniform(np.log(flux[0]), np.log(flux[1]), n)),
    )


def _trials(psf, n_stars, trials=8, shape=(512, 512), seed=1, **frame):
    """Errors and reported sigmas over pairs of frames at random known shifts, and the bound.

    Each pair has its own reference exposure, so that the errors are independent.
    """
    rng = np.random.default_rng(seed)
    detector = Detector(shape, read_noise=10.0, seed=1)
    stars = _field(shape, n_stars, rng)
    errors, sigmas, trusted = [], [], 0
    for shift in rng.uniform(-20, 20, (trials, 2)):
        reference = Reference(render(detector, stars, psf, rng, sky=SKY), refine="pixels")
        frame_pixels = render(detector, stars.moved(*shift), psf, rng, sky=SKY, **frame)
        measured = reference.measure(frame_pixels)
        errors.append((measured.x - shift[0], measured.y - shift[1]))
        sigmas.append((measured.sigma_x, measured.sigma_y))
        trusted += measured.ok
    bound = max(cramer_rao(detector, stars, psf, SKY))
    return np.array(errors), np.array(sigmas), bound, trusted


@pytest.mark.parametrize(
    ("psf", "n_stars", "size", "most"),
    [
        (Gaussian(1.5), 80, 512, 2.0),
        (Gaussian(3.0), 80, 512, 2.0),
        (Donut(40.0, softness=1.5), 40, 1024, 2.0),
    ],
    ids=["fwhm1.5", "fwhm3", "donut40"],
)
def test_the_pixels_reach_the_photon_bound_and_say_how_well(psf, n_stars, size, most):
    """Sky-limited fields: RMS within a small factor of the 2-D bound; err/sigma 0.5-2."""
    errors, sigmas, bound, trusted = _trials(psf, n_stars, shape=(size, size))
    rms = np.sqrt(np.mean(errors**2, axis=0))
    assert trusted == len(errors)
    assert np.all(rms <= most * bound), (rms, bound)
    pull = np.sqrt(np.mean((errors / sigmas) ** 2, axis=0))
    assert np.all((pull > 0.5) & (pull < 2.0)), pull


def test_the_projections_alone_are_several_times_less_precise():
    """So that the test above can fail: the paper's projections on the same kind of field."""
    rng = np.random.default_rng(1)
    detector = Detector((512, 512), read_noise=10.0, seed=1)
    stars = _field((512, 512), 80, rng)
    psf = Gaussian(1.5)
    reference = render(detector, stars, psf, rng, sky=SKY)
    frames = [(s, render(detector, stars.moved(*s), psf, rng, sky=SKY)) for s in [(3.3, -7.6)] * 6]
    errors = {}
    for refine in ("projections", "pixels"):
        ours = Reference(reference, refine=refine)
        errors[refine] = np.sqrt(np.mean([(ours.measure(f).x - s[0]) ** 2 for s, f in frames]))
    assert errors["projections"] > 3 * errors["pixels"], errors


@pytest.mark.parametrize(("wider", "cautious"), [(1.5, 0.5), (2.0, 0.3)])
def test_frames_in_worse_seeing_are_measured_and_say_how_well(wider, cautious):
    """The reference at FWHM 3, the frames at 4.5 or 6: the fit allows for the blur.

    Without it, each star's misfit (a ring the reference's stars do not have) left the
    shift near the truth but its uncertainty many times too large: frames refused.
    The blur is fitted to first order: at twice the FWHM what is left of the misfit
    makes the uncertainty cautious (error / sigma ~0.5), never too small.
    """
    shape = (512, 512)
    rng = np.random.default_rng(9)
    detector = Detector(shape, read_noise=10.0, seed=1)
    stars = _field(shape, 80, rng)
    errors, sigmas = [], []
    for shift in rng.uniform(-20, 20, (8, 2)):
        reference = Reference(render(detector, stars, Gaussian(3.0), rng, sky=SKY))
        frame = render(detector, stars.moved(*shift), Gaussian(3.0 * wider), rng, sky=SKY)
        measured = reference.measure(frame)
        assert measured.ok, measured.reason
        errors.append((measured.x - shift[0], measured.y - shift[1]))
        sigmas.append((measured.sigma_x, measured.sigma_y))
    errors, sigmas = np.array(errors), np.array(sigmas)
    bound = max(cramer_rao(detector, stars, Gaussian(3.0 * wider), SKY))
    assert np.all(np.sqrt(np.mean(errors**2, axis=0)) <= 3.0 * bound), (errors, bound)
    pull = np.sqrt(np.mean((errors / sigmas) ** 2, axis=0))
    assert np.all((pull > cautious) & (pull < 2.0)), pull


def _turned(stars: Stars, shape, degrees: float, scale: float, shift) -> Stars:
    """The stars turned and scaled about the frame centre, then moved by ``shift``."""
    cx, cy = 0.5 * (shape[1] - 1), 0.5 * (shape[0] - 1)
    angle = math.radians(degrees)
    x, y = stars.x - cx, stars.y - cy
    return Stars(
        cx + shift[0] + scale * (x * math.cos(angle) - y * math.sin(angle)),
        cy + shift[1] + scale * (x * math.sin(angle) + y * math.cos(angle)),
        stars.flux,
    )


@pytest.mark.parametrize(
    ("degrees", "scale"), [(0.3, 1.0), (-0.5, 1.0), (0.0, 1.004), (0.2, 0.997)]
)
def test_a_turn_and_a_change_of_scale_are_measured_about_the_centre(degrees, scale):
    shape = (512, 512)
    rng = np.random.default_rng(4)
    detector = Detector(shape, read_noise=10.0, seed=1)
    stars = _field(shape, 150, rng, flux=(1e4, 3e5))
    psf = Gaussian(3.0)
    reference = Reference(render(detector, stars, psf, rng, sky=SKY), refine="pixels")
    moved = _turned(stars, shape, degrees, scale, (4.3, -2.6))
    measured = reference.measure(render(detector, moved, psf, rng, sky=SKY))
    assert measured.ok, measured.reason
    assert abs(measured.x - 4.3) < 0.01 and abs(measured.y + 2.6) < 0.01, measured
    assert abs(measured.rotation - degrees) < 0.005, measured.rotation
    assert abs(measured.scale - scale) < 2e-4, measured.scale


def test_the_guide_point_reports_the_motion_of_the_target_pixel():
    shape = (512, 512)
    rng = np.random.default_rng(7)
    detector = Detector(shape, read_noise=10.0, seed=1)
    stars = _field(shape, 150, rng, flux=(1e4, 3e5))
    reference = render(detector, stars, Gaussian(3.0), rng, sky=SKY)
    frame = render(
        detector, _turned(stars, shape, 0.4, 1.0, (2.0, 1.0)), Gaussian(3.0), rng, sky=SKY
    )
    target = (400.0, 100.0)
    measured = Reference(reference, refine="pixels", guide_point=target).measure(frame)
    moved = _turned(
        Stars(np.array([target[0]]), np.array([target[1]]), np.ones(1)), shape, 0.4, 1.0, (2.0, 1.0)
    )
    assert measured.ok
    assert abs(measured.x - (moved.x[0] - target[0])) < 0.01
    assert abs(measured.y - (moved.y[0] - target[1])) < 0.01
    with pytest.raises(InputError, match="guide_point"):
        Reference(reference, guide_point=(1.0,))


def test_a_field_that_did_not_turn_reports_no_turn():
    shape = (512, 512)
    rng = np.random.default_rng(5)
    detector = Detector(shape, read_noise=10.0, seed=1)
    stars = _field(shape, 150, rng)
    reference = Reference(render(detector, stars, Gaussian(3.0), rng, sky=SKY), refine="pixels")
    for _ in range(4):
        measured = reference.measure(
            render(detector, stars.moved(1.7, 2.2), Gaussian(3.0), rng, sky=SKY)
        )
        assert measured.ok and measured.rotation == 0.0 and measured.scale == 1.0


@pytest.mark.parametrize(
    "frame",
    [
        {"cosmic_rays": 300},
        {"gradient": (0.5, -0.4)},
    ],
    ids=["cosmic-rays", "gradient"],
)
def test_defects_and_gradients_do_not_move_the_pixels_answer(frame):
    errors, _, bound, trusted = _trials(Gaussian(3.0), 80, trials=4, **frame)
    assert trusted == 4
    assert np.max(np.abs(errors)) < 6 * bound, (errors, bound)


def test_hot_columns_and_banding_do_not_move_the_pixels_answer():
    shape = (512, 512)
    rng = np.random.default_rng(2)
    detector = Detector(shape, read_noise=10.0, hot_columns=8, hot_pixels=300, banding=10.0, seed=3)
    stars = _field(shape, 80, rng)
    reference = Reference(render(detector, stars, Gaussian(3.0), rng, sky=SKY), refine="pixels")
    measured = reference.measure(
        render(detector, stars.moved(5.4, -3.2), Gaussian(3.0), rng, sky=SKY)
    )
    assert measured.ok and abs(measured.x - 5.4) < 0.01 and abs(measured.y + 3.2) < 0.01


def test_saturated_stars_and_nan_pixels_are_left_out():
    shape = (512, 512)
    rng = np.random.default_rng(6)
    detector = Detector(shape, read_noise=10.0, full_well=30000.0, seed=1)
    stars = _field(shape, 80, rng, flux=(3e3, 3e6))  # the brightest saturate
    reference = render(detector, stars, Gaussian(3.0), rng, sky=SKY)
    frame = render(detector, stars.moved(2.6, 1.3), Gaussian(3.0), rng, sky=SKY).astype(float)
    assert np.count_nonzero(frame >= 30000.0) > 10
    frame[100:140, 200:260] = np.nan
    measured = Reference(reference, refine="pixels").measure(frame)
    assert measured.ok and abs(measured.x - 2.6) < 0.01 and abs(measured.y - 1.3) < 0.01


def test_an_unknown_refinement_is_refused():
    with pytest.raises(InputError, match="refine must be one of"):
        Reference(np.ones((64, 64)), refine="stars")


@pytest.mark.realdata
def test_the_microobservatory_field_turns_as_its_stars_say(real):
    """The night's field turns by tenths of a degree; an independent star match agrees."""
    paths = sorted((real / "microobservatory-hatp32").glob("*.FITS.gz"))
    first = fits.getdata(paths[0])
    stars = stars_of(first)
    for index in (20, 60, 100):
        frame = fits.getdata(paths[index])
        measured = measure_shift(first, frame, refine="pixels")
        assert measured.ok, measured.reason
        rotation, shift, matched = similarity_of_stars(
            stars, stars_of(frame), first.shape, (measured.x, measured.y)
        )
        assert matched > 30
        assert abs(measured.rotation - rotation) < 0.01, (index, measured.rotation, rotation)
        assert abs(measured.x - shift[0]) < 0.1 and abs(measured.y - shift[1]) < 0.1


def _transform(shift, shape) -> np.ndarray:
    """The measured motion as a 3x3 matrix acting on (x, y, 1)."""
    cx, cy = 0.5 * (shape[1] - 1), 0.5 * (shape[0] - 1)
    angle = math.radians(shift.rotation)
    linear = shift.scale * np.array(
        [[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]]
    )
    matrix = np.eye(3)
    matrix[:2, :2] = linear
    matrix[:2, 2] = np.array([cx + shift.x, cy + shift.y]) - linear @ (cx, cy)
    return matrix


@pytest.mark.realdata
def test_composed_motions_close_over_the_night(real):
    """10 -> 60 then 60 -> 100 is 10 -> 100: within 0.05 px at the centre and 0.005 deg."""
    paths = sorted((real / "microobservatory-hatp32").glob("*.FITS.gz"))
    frames = {k: fits.getdata(paths[k]) for k in (10, 60, 100)}
    shape = frames[10].shape
    steps = {
        pair: measure_shift(frames[pair[0]], frames[pair[1]], refine="pixels")
        for pair in ((10, 60), (60, 100), (10, 100))
    }
    assert all(s.ok for s in steps.values()), steps
    composed = _transform(steps[60, 100], shape) @ _transform(steps[10, 60], shape)
    direct = _transform(steps[10, 100], shape)
    centre = np.array([0.5 * (shape[1] - 1), 0.5 * (shape[0] - 1), 1.0])
    assert np.max(np.abs((composed - direct) @ centre)) < 0.05
    turn = math.degrees(math.atan2(composed[1, 0], composed[0, 0]))
    assert abs(turn - steps[10, 100].rotation) < 0.005


def _pixel_parts(shape, seed, n_stars=120, **detector):
    """A rendered pair's projections and the reference's tiles (the parts the fit uses)."""
    from donutguide.measure.clean.projections import project
    from donutguide.measure.options import MeasureOptions
    from donutguide.measure.refine.pixels import PixelReference

    rng = np.random.default_rng(seed)
    camera = Detector(shape, read_noise=10.0, seed=seed, **detector)
    stars = _field(shape, n_stars, rng)
    options = MeasureOptions()
    reference = project(render(camera, stars, Gaussian(3.0), rng, sky=SKY), options)
    frame = project(
        render(camera, stars.moved(3.4, -2.2), Gaussian(3.0), rng, sky=SKY, cosmic_rays=200),
        options,
    )
    return reference, frame, PixelReference(reference)


def test_the_tiles_kept_hold_nearly_all_the_information_of_each_motion():
    """A fit touches only the tiles richest in information: fewer, losing < 1 % of it."""
    import donutguide.measure.refine.model as model
    from donutguide.measure.refine.fit import TileFit

    _, frame, pixels = _pixel_parts((1024, 1024), 3, n_stars=500)
    theta = np.array([3.4, -2.2, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    kept = ~TileFit(pixels, frame, theta).dropped
    information = pixels.information
    assert 96 <= kept.sum() < 0.8 * kept.size, (kept.sum(), kept.size)
    share = information[kept].sum(axis=0) / information.sum(axis=0)
    assert np.all(share >= model._INFORMATION) and model._INFORMATION >= 0.99, share
    # far off the frame's edge, only the tiles still inside are chosen from
    far = np.array([-700.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    inside = ~TileFit(pixels, frame, far).dropped
    assert inside.any() and np.all(pixels.patches.cols[inside] >= 700 - pixels.patches.size)
    beyond = np.array([-1100.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert TileFit(pixels, frame, beyond).dropped.all()
    assert pixels.refine(frame, (-1100.0, 0.0)) is None


def test_the_fit_on_the_chosen_tiles_is_as_precise_as_on_all():
    """Leaving out the tiles poor in information costs no measurable precision."""
    import donutguide.measure.refine.model as model

    errors = {}
    for share in (1.0, model._INFORMATION):
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(model, "_INFORMATION", share)
            found, _, bound, trusted = _trials(Gaussian(3.0), 150, trials=6, seed=9)
        assert trusted == 6
        errors[share] = np.sqrt(np.mean(found**2, axis=0)).max()
    assert errors[model._INFORMATION] < 1.1 * errors[1.0], errors
    assert errors[model._INFORMATION] < 2.0 * bound, (errors, bound)


@pytest.mark.parametrize("hot_pixels", [200, 6000], ids=["few-defects", "many-defects"])
def test_patches_are_cleaned_and_masked_as_the_whole_frame_would_be(hot_pixels):
    """Cleaning and masking only the patches gives what the whole frame's would, cut."""
    from scipy.ndimage import binary_dilation

    from donutguide.measure.clean.starlight import (
        Patches,
        bad_patches,
        starlight,
        starlight_patches,
    )

    _, frame, pixels = _pixel_parts((512, 512), 4, hot_columns=3, hot_pixels=hot_pixels)
    assert frame.corrections[0].size > 0.6 * hot_pixels  # hot pixels and cosmic rays
    patches = pixels.patches
    dy, dx = np.full(patches.rows.size, 3), np.arange(patches.rows.size) % 3 - 1
    every = np.arange(512)
    whole = frame.pixels - frame.sky.at(every[:, None], every[None, :])
    whole -= frame.level_x[None, :] + frame.level_y[:, None]
    np.subtract.at(whole, frame.corrections[:2], frame.corrections[2])
    assert np.allclose(starlight(frame), whole)
    cut = starlight_patches(frame, patches, dy, dx)
    assert np.allclose(cut, Patches(patches.rows, patches.cols, patches.size).of(whole, dy, dx))
    bad = np.zeros((512, 512), dtype=bool)
    bad[frame.corrections[0], frame.corrections[1]] = True
    bad = binary_dilation(bad, iterations=2)
    inner = Patches(patches.rows + 9, patches.cols + 9, patches.size - 18)
    assert np.array_equal(bad_patches(frame, inner), inner.of(bad))


def test_a_frame_saturates_where_its_brightest_pixels_say():
    """The search for defects finds the brightest pixels; the whole frame agrees."""
    from dataclasses import replace

    from donutguide.measure.clean.projections import project
    from donutguide.measure.clean.starlight import saturation
    from donutguide.measure.options import MeasureOptions

    rng = np.random.default_rng(6)
    for brightest, clips in ((3e6, True), (1e5, False)):
        camera = Detector((256, 256), read_noise=10.0, full_well=30000.0, seed=1)
        stars = _field((256, 256), 30, rng, flux=(3e3, brightest))
        image = render(camera, stars, Gaussian(3.0), rng, sky=SKY)
        for threshold in (8.0, 80.0):  # below and above the 50 sigmas of a clipped star
            frame = project(image, MeasureOptions(defect_threshold=threshold))
            assert frame.brightest is not None
            level = saturation(frame)
            assert level == saturation(replace(frame, brightest=None)), (brightest, threshold)
            assert np.isfinite(level) == clips


def test_no_tile_of_the_reference_holds_a_clipped_star_even_in_its_margin():
    """Smoothing would spread a clipped star's light from the margin into the tile."""
    from donutguide.measure.clean.projections import project
    from donutguide.measure.options import MeasureOptions
    from donutguide.measure.refine.pixels import PixelReference

    rng = np.random.default_rng(12)
    detector = Detector((512, 512), read_noise=10.0, full_well=30000.0, seed=1)
    image = render(detector, _field((512, 512), 150, rng, flux=(3e4, 3e6)), Gaussian(3.0), rng)
    clipped = image == image.max()
    assert np.count_nonzero(clipped) > 100
    pixels = PixelReference(project(image, MeasureOptions()))
    assert pixels.patches.rows.size > 50
    assert not pixels.patches.of(clipped).any()
