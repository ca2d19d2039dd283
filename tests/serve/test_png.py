"""The thumbnail's PNG encoder, read back by a real decoder (Pillow, matplotlib's own)."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from donutguide import InputError
from donutguide.serve.monitor.png import encode_png, stretch


@pytest.mark.parametrize("shape", [(1, 1), (3, 7), (64, 48)])
def test_a_png_decodes_to_the_same_pixels(shape):
    image = np.random.default_rng(0).integers(0, 256, size=shape, dtype=np.uint8)
    decoded = Image.open(io.BytesIO(encode_png(image)))
    assert decoded.mode == "L"
    assert decoded.size == (shape[1], shape[0])  # width, height
    np.testing.assert_array_equal(np.asarray(decoded), image)


@pytest.mark.parametrize(
    "image",
    [np.zeros((4, 4), dtype=np.float32), np.zeros((2, 2, 3), np.uint8), np.zeros((0, 5), np.uint8)],
)
def test_what_is_not_a_grey_uint8_image_is_refused_saying_what_it_was(image):
    with pytest.raises(InputError, match="received an array of shape") as caught:
        encode_png(image)
    assert f"{image.shape} and dtype {image.dtype}" in str(caught.value)


def test_the_stretch_spans_black_to_white_and_keeps_the_order():
    sky = np.random.default_rng(1).normal(1000.0, 10.0, size=(50, 50))
    sky[25, 25] = 60_000.0  # a bright star
    shown = stretch(sky)
    assert shown.dtype == np.uint8
    assert shown.min() == 0 and shown.max() == 255
    assert shown[25, 25] == 255
    order = np.argsort(sky, axis=None)
    assert np.all(np.diff(shown.ravel()[order].astype(int)) >= 0)  # monotonic


def test_a_flat_or_empty_image_stretches_without_dividing_by_zero():
    assert np.all(stretch(np.full((3, 3), 7.0)) == 128)
    assert np.all(stretch(np.full((3, 3), np.nan)) == 0)
