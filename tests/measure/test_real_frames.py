"""Real telescope frames with independent knowledge of their motion (see MANIFEST.md)."""

from __future__ import annotations

import numpy as np
import pytest
from astropy.io import fits

from donutguide import Reason, Reference, measure_shift
from donutguide.io import read_frame
from tests.helpers import NITES_002, similarity_of_stars, stars_of


def test_nites_frames_give_the_fields_motion(data):
    """The original package's tests expect corrections (-0.73, +2.29) and (-2.25, +2.62).

    NITES's stars do not move as one: cut out one by one and cross-correlated, the 30
    brightest moved by (+0.70 ... +1.0, -2.2 ... -2.5) px from frame 1 to frame 2, median
    (+0.85, -2.39); the published values are its brightest star's motion (a whole-frame
    correlation of the projections weights each star by its flux squared, and that star
    has four times the next one's light). The four quadrants' shifts differ by ~0.1 px
    with either refinement. So the field's motion is known to ~0.15 px, and an
    uncertainty below ~0.05 px is all a measurement can honestly claim of it.
    """
    reference = Reference(data / "J17490840-001.fit.gz")
    expected = {"002": NITES_002, "003": (2.25, -2.62)}
    for name, (x, y) in expected.items():
        shift = reference.measure(data / f"J17490840-{name}.fit.gz")
        assert shift.ok, shift.reason
        assert abs(shift.x - x) < 0.15 and abs(shift.y - y) < 0.15, shift
        assert shift.sigma_x < 0.05 and shift.sigma_y < 0.05


def test_kepler_pixel_file_tracks_the_pipeline_motion(data):
    """Kepler's POS_CORR gives the image motion per cadence: peak to peak ~0.01 px."""
    with fits.open(data / "kplr-tabby-100-cadences.fits.gz") as hdus:
        table = hdus[1].data
        flux, quality = table["FLUX"], table["QUALITY"]
        column, row = table["POS_CORR1"], table["POS_CORR2"]
    good = np.flatnonzero((quality == 0) & np.isfinite(column) & np.isfinite(row))
    reference = Reference(flux[good[0]])
    shifts = [reference.measure(flux[i]) for i in good]
    x = np.array([s.x for s in shifts])
    y = np.array([s.y for s in shifts])
    assert np.corrcoef(x, column[good])[0, 1] >= 0.95
    assert np.corrcoef(y, row[good])[0, 1] >= 0.95
    assert np.ptp(x) < 0.05  # the stamp hardly moves: no wild numbers


@pytest.mark.realdata
def test_microobservatory_shifts_close_on_themselves(real):
    """shift(1->j) + shift(j->k) = shift(1->k); 2-D cross-correlation gets ~0.05 px rms."""
    paths = sorted((real / "microobservatory-hatp32").glob("*.FITS.gz"))[:40]
    frames = [read_frame(p).data for p in paths]
    references = {}

    def shift(i, j):
        if i not in references:
            references[i] = Reference(frames[i])
        return references[i].measure(frames[j])

    rng = np.random.default_rng(0)
    errors = []
    for _ in range(30):
        j, k = sorted(rng.choice(np.arange(1, len(frames)), 2, replace=False))
        a, b, c = shift(0, j), shift(j, k), shift(0, k)
        assert a.ok and b.ok and c.ok
        errors.append((a.x + b.x - c.x, a.y + b.y - c.y))
    rms = np.sqrt(np.mean(np.square(errors), axis=0))
    assert np.all(rms <= 0.05), rms
    assert np.max(np.abs(errors)) <= 0.12


@pytest.mark.realdata
def test_microobservatory_night_drift_comes_out(real):
    """About -273 px in x and +20 px in y at the centre from the first frame to the last,
    the field turned by -0.57 degrees, as the stars matched one by one say."""
    paths = sorted((real / "microobservatory-hatp32").glob("*.FITS.gz"))
    first, last = fits.getdata(paths[0]), fits.getdata(paths[-1])
    shift = measure_shift(first, last)
    assert shift.ok, shift.reason
    rotation, centre, matched = similarity_of_stars(
        stars_of(first), stars_of(last), first.shape, (shift.x, shift.y)
    )
    assert matched > 20
    assert abs(shift.rotation - rotation) < 0.01, (shift.rotation, rotation)
    assert abs(shift.x - centre[0]) < 0.2 and abs(shift.y - centre[1]) < 0.2


@pytest.mark.realdata
def test_every_frame_of_the_turning_microobservatory_night_is_trusted(real):
    """142 frames, the field turning by up to 0.57 degrees: all line up with the first."""
    paths = sorted((real / "microobservatory-hatp32").glob("*.FITS.gz"))
    reference = Reference(paths[0])
    refused = [
        (path.name, shift.code) for path in paths[1:] if not (shift := reference.measure(path)).ok
    ]
    assert len(paths) == 142 and refused == []


@pytest.mark.realdata
def test_m13_drift_is_found_despite_the_banding(real):
    """Faint unguided frames drifting ~-12 px per frame, on an uncalibrated detector.

    A plain 2-D correlation after removing row medians peaks at (-11, +1) px for
    1->2, (-14, +2) for 2->3 and (-25, +4) for 1->3 (whole pixels: +-0.5 px from the
    rounding alone; the same correlation on frames smoothed by 1 to 3 px peaks at x =
    -12 or -13 for 2->3); the detector's own pattern, the same in every frame, pins a
    naive correlation at 0. The frames hold starlight for about 0.3 px: measured and
    trusted under the default limit (``max_sigma`` 0.5 px), and refused as too
    uncertain, not as unlike, by an observer who asks for 0.15 px.
    """
    paths = sorted((real / "m13-banding").glob("*.fits"))
    answers = {(0, 1): (-11.0, 1.0), (1, 2): (-14.0, 2.0), (0, 2): (-25.0, 4.0)}
    shifts = {pair: measure_shift(paths[pair[0]], paths[pair[1]]) for pair in answers}
    for pair, (x, y) in answers.items():
        shift = shifts[pair]
        assert shift.ok, (pair, shift.reason)
        assert abs(shift.x - x) < 1.25 and abs(shift.y - y) < 1.25, (pair, shift)
        # faint frames: the uncertainty says so rather than claiming precision
        assert 0.1 < shift.sigma_x < 0.5 and 0.1 < shift.sigma_y < 0.5, (pair, shift)
    closure = [shifts[0, 1].x + shifts[1, 2].x - shifts[0, 2].x]
    closure.append(shifts[0, 1].y + shifts[1, 2].y - shifts[0, 2].y)
    assert max(map(abs, closure)) < 1.0, closure
    for axis, error in zip("xy", closure, strict=True):
        spread = np.sqrt(sum(getattr(s, f"sigma_{axis}") ** 2 for s in shifts.values()))
        assert abs(error) < 3 * spread, (axis, error, spread)
    strict = measure_shift(paths[0], paths[1], max_sigma=0.15)
    assert not strict.ok and strict.code is Reason.UNCERTAIN, strict.reason
    assert abs(strict.x - shifts[0, 1].x) < 1e-9 and abs(strict.y - shifts[0, 1].y) < 1e-9


def _light_centroid(path) -> np.ndarray:
    """(x, y) of the light above 5 noise sigmas of the median sky (MAD), weighted by itself."""
    image = fits.getdata(path).astype(float)
    light = image - np.median(image)
    noise = 1.4826 * np.median(np.abs(light))
    weights = np.where(light > 5 * noise, light, 0.0)
    rows, cols = np.indices(image.shape)
    return np.array([(weights * cols).sum(), (weights * rows).sum()]) / weights.sum()


AUXTEL_PAIRS = {
    "intra": ("1579925613-16Pup_intra-0-1.fits", "1579925833-16Pup_intra-0-1.fits"),
    "extra": ("1579925662-16Pup_extra-0-1.fits", "1579925882-16Pup_extra-0-1.fits"),
}


@pytest.mark.realdata
@pytest.mark.parametrize("pair", sorted(AUXTEL_PAIRS))
def test_auxtel_changed_donut_moves_as_its_light(real, pair):
    """One bright star whose ring changed shape in 220 s: trusted, as its light moved.

    The fits that line up the ring's edges disagree (the pixels' creeps ~0.03 px a
    step and does not settle, 2.5 px from the light on the intra-focal pair; the
    projections' peak lies 0.7 px from it). The light's centroid moved by about
    (+4.8, +56.0) and (+4.3, +57.7) px. The answer must lie within 0.75 px of it,
    within 3 sigmas, with sigma <= 0.5 px, and the uncertainty must hold the shape
    change: the projections' answer lies within 2 sigmas of it.
    """
    folder = real / "auxtel-donuts"
    before, after = (folder / name for name in AUXTEL_PAIRS[pair])
    moved = _light_centroid(after) - _light_centroid(before)
    shift = measure_shift(before, after)
    assert shift.ok, shift.reason
    projected = measure_shift(before, after, refine="projections", max_sigma=np.inf)
    axes = zip(
        (shift.x, shift.y),
        (shift.sigma_x, shift.sigma_y),
        moved,
        (projected.x, projected.y),
        strict=True,
    )
    for value, sigma, truth, other in axes:
        assert sigma <= 0.5, shift
        assert abs(value - truth) <= min(0.75, 3 * sigma), (shift, moved)
        assert abs(value - other) <= 2 * sigma, (shift, projected)
    # the projections alone: trusted near the light, with an uncertainty that holds the
    # shape change (their own said 0.001 px along y where they lay 0.14 px off the light)
    alone = measure_shift(before, after, refine="projections")
    assert alone.ok, alone.reason
    errors = np.abs(np.subtract((alone.x, alone.y), moved))
    assert np.all(errors <= 0.75), (alone, moved)
    assert np.all(errors <= 3 * np.array([alone.sigma_x, alone.sigma_y])), (alone, moved)


@pytest.mark.realdata
def test_auxtel_donut_pairs_agree_with_each_other(real):
    """Intra- and extra-focal pairs 220 s apart saw about the same motion (~(+4.6, +56.8) px).

    Their light centroids' motions differ by (0.45, 1.7) px. With no limit on the
    uncertainty the fits' answers stand, each with an uncertainty that says so.
    """
    folder = real / "auxtel-donuts"
    intra, extra = (
        measure_shift(*(folder / name for name in AUXTEL_PAIRS[pair]), max_sigma=np.inf)
        for pair in ("intra", "extra")
    )
    assert intra.ok and extra.ok, (intra.reason, extra.reason)
    assert abs(intra.x - extra.x) < 1.5 and abs(intra.y - extra.y) < 2.5
    assert abs(intra.x - 4.9) < 1.0 and abs(intra.y - 55.9) < 1.0
    assert abs(extra.x - 4.3) < 1.0 and abs(extra.y - 57.7) < 1.0
    for shift in (intra, extra):  # the fits' uncertainty says the shape changed
        assert max(shift.sigma_x, shift.sigma_y) > 0.4, shift


@pytest.mark.realdata
def test_compressed_dslr_frames_give_the_known_offset(real):
    """PANOPTES Bayer frames, the later one tile-compressed.

    The MANIFEST's rough (-0.2, -1.9) px is the later-to-earlier offset; a 2-D
    phase correlation of 3x3-median-filtered frames (upsampled 50x) gives
    (+0.42, +1.70) px from the earlier (unsolved) to the later (solved) frame.
    """
    folder = real / "panoptes-dslr"
    shift = measure_shift(folder / "unsolved.fits", folder / "solved.fits.fz")
    assert shift.ok, shift.reason
    assert abs(shift.x - 0.42) < 0.15 and abs(shift.y - 1.70) < 0.15


def test_overscan_is_trimmed_from_the_header(data):
    reference = Reference(data / "saao-a8280271.fits.gz")
    assert reference.window.x0 == 16 and reference.window.x1 == 528
    untrimmed = Reference(data / "saao-a8280271.fits.gz", trim=False)
    assert untrimmed.window.x0 == 0 and untrimmed.window.x1 == 536


def test_real_frame_cut_at_known_integer_offsets(data):
    """Two windows of one real frame, offset by whole pixels: an exact shift."""
    image = read_frame(data / "kplr-ffi_ch01_test.fits.gz").data
    for dy, dx in [(0, 0), (3, -5), (-7, 11)]:
        reference = image[20:170, 20:170]
        frame = image[20 - dy : 170 - dy, 20 - dx : 170 - dx]
        shift = measure_shift(reference, frame)
        assert shift.ok, shift.reason
        assert abs(shift.x - dx) < 0.02 and abs(shift.y - dy) < 0.02, (dx, dy, shift)


def test_large_offsets_of_a_small_real_frame_are_right_or_refused(data):
    """Windows of a 200 px frame offset by up to 40 px share only 2/3 of their sky: a
    measurement may be refused, but one that is trusted must be right (these two once
    matched a bright star to a faint one, 10x the reference's light, and were trusted)."""
    image = read_frame(data / "kplr-ffi_ch01_test.fits.gz").data.astype(float)
    reference = image[40:160, 40:160]
    engine = Reference(reference, max_shift=45)
    for dx, dy in [(-37, 17), (-38, 23), (25, -30), (-12, 33)]:
        frame = image[40 - dy : 160 - dy, 40 - dx : 160 - dx]
        shift = engine.measure(frame)
        if shift.ok:
            assert abs(shift.x - dx) < 0.05 and abs(shift.y - dy) < 0.05, (dx, dy, shift)
        else:
            assert shift.reason


def test_a_bright_star_coming_in_at_the_edge_is_measured_without_the_edges(data):
    """A saturated star just outside the reference's window (column 181 of the FFI)
    comes into the frame at its edge and outweighs the field in the projections; the
    first answer does not line up in 2-D, and the frame is measured again without a
    band at its edges (as the original's border would have it)."""
    image = read_frame(data / "kplr-ffi_ch01_test.fits.gz").data.astype(float)
    image = np.where(np.isfinite(image), image, np.nanmedian(image))
    engine = Reference(image[20:180, 20:180], max_shift=25)
    for dx, dy in [(-5, 4), (-8, 5), (-11, -3), (-16, 12)]:
        frame = image[20 - dy : 180 - dy, 20 - dx : 180 - dx]
        shift = engine.measure(frame)
        assert shift.ok, (dx, dy, shift.reason)
        assert abs(shift.x - dx) < 0.05 and abs(shift.y - dy) < 0.05, (dx, dy, shift)
