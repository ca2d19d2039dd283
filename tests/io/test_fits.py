"""Reading frames: compressed files, HDU choice, unscaled integers."""

from __future__ import annotations

import numpy as np
import pytest
from astropy.io import fits

from donutguide import InputError
from donutguide.io import parse_section, read_frame


def test_gzip_frames_are_read_in_their_stored_integer_type(data):
    frame = read_frame(data / "J17490840-001.fit.gz")
    assert frame.data.shape == (1027, 1056)
    assert frame.data.dtype == np.int16  # BZERO not applied: an offset changes no shift
    assert frame.data.dtype.isnative
    assert frame.keyword("EXPTIME") == 20.0
    assert frame.hdu == 0


def test_the_first_image_hdu_is_chosen(tmp_path):
    path = tmp_path / "ext.fits"
    fits.HDUList(
        [fits.PrimaryHDU(), fits.ImageHDU(np.arange(64.0).reshape(8, 8), name="SCI")]
    ).writeto(path)
    assert read_frame(path).hdu == 1
    assert read_frame(path, hdu="SCI").data[1, 0] == 8.0


def test_a_cube_is_refused_with_its_shape(tmp_path):
    path = tmp_path / "cube.fits"
    fits.PrimaryHDU(np.zeros((3, 8, 8), dtype=np.float32)).writeto(path)
    with pytest.raises(InputError, match=r"3-D image of shape \(3, 8, 8\)"):
        read_frame(path)


def test_a_missing_hdu_lists_what_there_is(tmp_path):
    path = tmp_path / "one.fits"
    fits.PrimaryHDU(np.zeros((8, 8))).writeto(path)
    with pytest.raises(InputError, match=r"no HDU 'SCI'.*PRIMARY"):
        read_frame(path, hdu="SCI")


def test_bscale_is_applied_when_it_is_not_one(tmp_path):
    path = tmp_path / "scaled.fits"
    hdu = fits.PrimaryHDU(np.array([[1, 2], [3, 4]], dtype=np.int16))
    hdu.header["BSCALE"] = 2.0
    hdu.writeto(path)
    with fits.open(path, mode="update", do_not_scale_image_data=True) as hdus:
        hdus[0].header["BSCALE"] = 2.0
    assert read_frame(path).data[1, 1] == 8.0


@pytest.mark.realdata
def test_tile_compressed_frames_are_read(real):
    frame = read_frame(real / "panoptes-dslr" / "solved.fits.fz")
    assert frame.data.shape == (700, 700)
    assert frame.hdu == 1


def test_sections_are_fits_order_and_one_based():
    assert parse_section("[17:528,1:520]") == (slice(0, 520), slice(16, 528))
    with pytest.raises(InputError, match="x1:x2,y1:y2"):
        parse_section("17:528")


@pytest.mark.parametrize("dtype", ["u1", "i2", "u2", "i4", "i8", "f4", "f8"])
@pytest.mark.parametrize("name", ["frame.fits", "frame.fits.gz"])
def test_every_pixel_type_reads_as_astropy_stores_it_in_native_order(tmp_path, dtype, name):
    rng = np.random.default_rng(7)
    info = np.iinfo(dtype) if dtype[0] in "iu" else None
    if info is None:
        pixels = rng.normal(1000.0, 300.0, (301, 257)).astype(dtype)
        pixels[5, 7] = np.nan
    else:  # the whole range, so that every byte of a value matters
        pixels = rng.integers(info.min, info.max, (301, 257), dtype=dtype, endpoint=True)
    path = tmp_path / name
    fits.PrimaryHDU(pixels).writeto(path)
    frame = read_frame(path)
    with fits.open(path, do_not_scale_image_data=True) as hdus:
        stored = hdus[0].data
    assert frame.data.dtype.isnative
    assert frame.data.dtype == stored.dtype.newbyteorder("=")
    np.testing.assert_array_equal(frame.data, stored)


def test_a_plain_file_cut_short_says_how_much_is_missing(tmp_path):
    path = tmp_path / "short.fits"
    fits.PrimaryHDU(np.ones((600, 700), dtype=np.float32)).writeto(path)
    content = path.read_bytes()
    path.write_bytes(content[: len(content) // 2])
    with pytest.raises(InputError, match=r"short.fits is truncated: .*700×600 image"):
        read_frame(path)
