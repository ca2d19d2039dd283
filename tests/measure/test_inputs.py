"""What the measurement accepts, and the clear errors for what it does not."""

from __future__ import annotations

import numpy as np
import pytest
from astropy.io import fits

from donutguide import InputError, MeasureOptions, Reference, measure_shift
from tests.helpers import rendered_pair

SHIFT = (2.4, -1.3)


@pytest.fixture(scope="module")
def pair():
    reference, frame, _ = rendered_pair(SHIFT, shape=(200, 240), n_stars=40, flux=(1e4, 2e5))
    return reference, frame


@pytest.mark.parametrize("dtype", [np.uint16, np.int16, np.int32, np.int64, np.float32, np.float64])
def test_every_integer_and_float_dtype_gives_the_same_shift(pair, dtype):
    reference, frame = pair
    if dtype == np.int16:
        reference, frame = reference.astype(np.int32) - 1000, frame.astype(np.int32) - 1000
    shift = measure_shift(reference.astype(dtype), frame.astype(dtype))
    plain = measure_shift(reference, frame)
    assert shift.ok
    assert abs(shift.x - plain.x) < 1e-6 and abs(shift.y - plain.y) < 1e-6


def test_an_offset_and_a_positive_scale_do_not_change_the_shift(pair):
    reference, frame = (a.astype(np.float64) for a in pair)
    plain = measure_shift(reference, frame)
    scaled = measure_shift(3.0 * reference - 500.0, 3.0 * frame - 500.0)
    assert abs(scaled.x - plain.x) < 1e-6 and abs(scaled.y - plain.y) < 1e-6


def test_swapping_reference_and_frame_negates_the_shift(pair):
    forward = measure_shift(*pair)
    backward = measure_shift(pair[1], pair[0])
    assert abs(forward.x + backward.x) < 0.01 and abs(forward.y + backward.y) < 0.01


def test_nan_pixels_are_excluded_not_an_error(pair):
    reference, frame = (a.astype(np.float32) for a in pair)
    frame = frame.copy()
    frame[:, 100] = np.nan  # a dead column
    frame[np.random.default_rng(1).integers(0, 200, 50), np.arange(50)] = np.nan
    frame[:12, 200:] = np.nan  # a corner off the mosaic
    shift = measure_shift(reference, frame)
    assert shift.ok, shift.reason
    assert abs(shift.x - SHIFT[0]) < 0.05 and abs(shift.y - SHIFT[1]) < 0.05
    reference_with_hole = reference.copy()
    reference_with_hole[:12, 200:] = np.nan  # the same NaN in both: no rebuild needed
    again = measure_shift(reference_with_hole, frame)
    assert abs(again.x - shift.x) < 0.02 and abs(again.y - shift.y) < 0.02


def test_a_mask_excludes_a_dead_column(pair):
    reference, frame = (a.copy() for a in pair)
    reference[:, 120] = 0
    frame[:, 120] = 0
    mask = np.zeros(reference.shape, dtype=bool)
    mask[:, 120] = True
    shift = measure_shift(reference, frame, mask=mask)
    assert shift.ok, shift.reason
    assert abs(shift.x - SHIFT[0]) < 0.05


def test_a_mask_from_a_fits_file(pair, tmp_path):
    mask = np.zeros(pair[0].shape, dtype=np.uint8)
    mask[:, :5] = 1
    path = tmp_path / "mask.fits"
    fits.PrimaryHDU(mask).writeto(path)
    shift = measure_shift(*pair, mask=path)
    assert shift.ok


def test_a_region_and_a_border_restrict_the_pixels(pair):
    reference = Reference(pair[0], region=(20, 180, 30, 210), border=4)
    assert reference.window.shape == (160, 180)
    shift = reference.measure(pair[1])
    assert shift.ok and abs(shift.x - SHIFT[0]) < 0.05
    section = Reference(pair[0], region="[31:210,21:180]")
    assert section.window == Reference(pair[0], region=(20, 180, 30, 210)).window


@pytest.mark.parametrize(
    ("image", "words"),
    [
        (np.zeros((3, 50, 50)), "2-D"),
        (np.zeros(100), "2-D"),
        (np.zeros((0, 10)), "empty"),
        (np.full((50, 50), np.nan), "finite"),
        (np.zeros((50, 50), dtype=complex), "dtype"),
        ("no-such-file.fits", "no such file"),
    ],
)
def test_unusable_references_raise_input_error_naming_the_problem(image, words):
    with pytest.raises(InputError, match=words):
        Reference(image)


def test_a_frame_of_another_shape_is_refused(pair):
    reference = Reference(pair[0])
    with pytest.raises(InputError, match=r"shape \(100, 100\).*\(200, 240\)"):
        reference.measure(np.zeros((100, 100)))


def test_input_error_is_a_value_error():
    with pytest.raises(ValueError, match="2-D"):
        Reference(np.zeros(5))


@pytest.mark.parametrize(
    "options",
    [{"estimator": "cubic"}, {"max_sigma": -1}, {"lowpass": 0}, {"max_shift": 0}, {"blur": 2}],
)
def test_bad_options_are_refused(pair, options):
    with pytest.raises(InputError):
        Reference(pair[0], **options)


def test_options_are_keyword_only(pair):
    with pytest.raises(TypeError):
        Reference(pair[0], (0, 10, 0, 10))  # type: ignore[misc]
    assert MeasureOptions().estimator == "fourier"


def test_truncated_and_corrupt_fits_files_raise_input_error(tmp_path, data):
    raw = (data / "J17490840-001.fit.gz").read_bytes()
    import gzip

    plain = gzip.decompress(raw)
    truncated = tmp_path / "truncated.fits"
    truncated.write_bytes(plain[: len(plain) // 2])
    corrupt = tmp_path / "corrupt.fits"
    corrupt.write_bytes(b"this is not a FITS file" * 200)
    for path in (truncated, corrupt):
        with pytest.raises(InputError, match=str(path.name)):
            Reference(path)


def test_a_table_only_file_says_it_holds_no_image(data):
    with pytest.raises(InputError, match="is a table, not an image"):
        Reference(data / "kplr-tabby-100-cadences.fits.gz", hdu=1)


def test_options_as_one_object_and_by_name_agree(pair):
    reference, frame = pair
    as_object = Reference(reference, options=MeasureOptions(max_shift=20.0, estimator="parabola"))
    by_name = Reference(reference, max_shift=20.0, estimator="parabola")
    mixed = Reference(reference, options=MeasureOptions(max_shift=20.0), estimator="parabola")
    assert as_object.options == by_name.options == mixed.options
    assert as_object.measure(frame) == by_name.measure(frame)


@pytest.mark.parametrize(
    ("options", "words"),
    [
        ({"options": {"max_shift": 20}}, "must be a MeasureOptions, got dict"),
        ({"maxshift": 20}, "maxshift"),
    ],
)
def test_options_that_are_not_options_are_named(pair, options, words):
    with pytest.raises(InputError, match=words):
        Reference(pair[0], **options)
