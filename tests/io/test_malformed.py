"""Malformed and hostile FITS files: each is an InputError naming the file, never another error."""

from __future__ import annotations

import gzip
import zlib

import numpy as np
import pytest
from astropy.io import fits

from donutguide import InputError
from donutguide.io import read_frame
from donutguide.io.limits import check_inflated_size


def _card(text: str) -> bytes:
    return text.ljust(80).encode("ascii")


def _good(tmp_path) -> bytes:
    path = tmp_path / "good.fits"
    fits.PrimaryHDU(np.arange(50 * 60, dtype=np.int16).reshape(50, 60)).writeto(path)
    return path.read_bytes()


def _write(tmp_path, name: str, content: bytes):
    path = tmp_path / name
    path.write_bytes(gzip.compress(content) if name.endswith(".gz") else content)
    return path


@pytest.mark.parametrize("name", ["blank.fits", "blank.fits.gz"])
def test_a_blanked_naxis2_card_is_named(tmp_path, name):
    content = bytearray(_good(tmp_path))
    start = content.find(b"NAXIS2  ")
    content[start : start + 80] = b" " * 80
    path = _write(tmp_path, name, bytes(content))
    with pytest.raises(InputError, match=rf"{name} has no NAXIS2 card"):
        read_frame(path)


@pytest.mark.parametrize("name", ["exptime.fits", "exptime.fits.gz"])
def test_an_unparsable_card_is_named_with_its_file(tmp_path, name):
    content = bytearray(_good(tmp_path))
    end = content.find(b"END     ")
    content[end : end + 160] = _card("EXPTIME =                1.2.3") + _card("END")
    path = _write(tmp_path, name, bytes(content))
    with pytest.raises(InputError, match=rf"{name} has a header card .*EXPTIME = +1\.2\.3"):
        read_frame(path)


def test_a_file_without_simple_is_refused_without_advice_to_force_it(tmp_path):
    content = _good(tmp_path).replace(b"SIMPLE  =", b"SIMPXE  =", 1)
    path = _write(tmp_path, "nosimple.fits", content)
    with pytest.raises(InputError, match=r"nosimple\.fits") as caught:
        read_frame(path)
    assert "ignore_missing_simple" not in str(caught.value)


def test_a_gzip_bomb_is_refused_before_it_is_inflated(tmp_path):
    header = fits.Header([("SIMPLE", True), ("BITPIX", 16), ("NAXIS", 2)])
    header["NAXIS1"], header["NAXIS2"] = 40000, 40000  # 3 GB of pixels declared
    path = tmp_path / "bomb.fits.gz"
    path.write_bytes(gzip.compress(header.tostring().encode() + bytes(1 << 20)))
    with pytest.raises(InputError, match=r"bomb.fits.gz declares an image of 3052 MiB"):
        read_frame(path)


def test_a_stream_inflating_past_the_limit_is_refused_in_small_pieces(tmp_path):
    path = tmp_path / "long.fits.gz"
    squeeze = zlib.compressobj(9, zlib.DEFLATED, 31)
    path.write_bytes(squeeze.compress(bytes(8 << 20)) + squeeze.flush())
    check_inflated_size(str(path), limit=9 << 20)  # within the limit: nothing said
    with pytest.raises(InputError, match=r"long.fits.gz inflates to more than 4 MiB"):
        check_inflated_size(str(path), limit=4 << 20)


def test_a_truncated_gzip_frame_says_how_much_is_missing(tmp_path):
    content = _good(tmp_path)
    path = _write(tmp_path, "short.fits.gz", content[: len(content) - 6000])
    with pytest.raises(InputError, match=r"short\.fits\.gz is truncated"):
        read_frame(path)


def test_a_gzip_frame_reads_the_same_pixels_as_the_plain_file(tmp_path):
    content = _good(tmp_path)
    path = _write(tmp_path, "good.fits.gz", content)
    frame = read_frame(path)
    assert frame.data.dtype.isnative
    np.testing.assert_array_equal(frame.data, np.arange(3000).reshape(50, 60))
