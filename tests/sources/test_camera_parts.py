"""The guide camera's pieces that need no server: names, sub-frames, ImageBytes."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from donutguide.config import Config, ConfigError
from donutguide.errors import InputError
from donutguide.sources.alpaca_camera import image_from_bytes
from donutguide.sources.camera import CameraError, Readout, Subframe
from donutguide.sources.camera_loop import subframe_around
from donutguide.sources.camera_spec import CameraSpec, parse_camera


@pytest.mark.parametrize(
    ("text", "spec"),
    [
        (
            "indi:CCD Simulator@127.0.0.1:7624",
            CameraSpec("indi", "127.0.0.1:7624", "CCD Simulator"),
        ),
        ("indi:ZWO CCD ASI120MM@[::1]:7624", CameraSpec("indi", "[::1]:7624", "ZWO CCD ASI120MM")),
        ("indi:Guider@unix:/run/indi.sock", CameraSpec("indi", "unix:/run/indi.sock", "Guider")),
        ("alpaca:192.168.1.5:11111/0", CameraSpec("alpaca", "192.168.1.5:11111", 0)),
        ("alpaca:localhost:32323/2", CameraSpec("alpaca", "localhost:32323", 2)),
    ],
)
def test_camera_names_parse(text, spec):
    assert parse_camera(text) == spec


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("indi:CCD Simulator", "names no server"),
        ("indi:@127.0.0.1:7624", "names no device"),
        ("indi:CCD@nowhere", "where host:port"),
        ("alpaca:127.0.0.1:11111", "alpaca:HOST:PORT/N"),
        ("alpaca:127.0.0.1/0", "alpaca:HOST:PORT/N"),
        ("ascom:camera", "names no backend"),
    ],
)
def test_a_bad_camera_name_says_what_is_expected(text, words):
    with pytest.raises(InputError, match="expected") as caught:
        parse_camera(text)
    assert words in str(caught.value) and repr(text) in str(caught.value)


def test_the_configuration_checks_the_camera_source():
    table = {"mount": {"backend": "none"}, "camera": {"plate_scale": 1.0}}
    table["camera"]["source"] = "indi:CCD Simulator"
    with pytest.raises(ConfigError, match=r"camera.source .* names no server"):
        Config.from_dict(table)
    table["camera"]["source"] = "alpaca:127.0.0.1:11111/0"
    assert Config.from_dict(table).camera.source == "alpaca:127.0.0.1:11111/0"


def test_a_subframe_is_centred_and_kept_on_the_sensor():
    assert subframe_around((639.5, 511.5), 400, (1280, 1024), 2) == Subframe(440, 312, 400, 400)
    corner = subframe_around((10.0, 1000.0), 400, (1280, 1024), 2)
    assert (corner.x, corner.y + corner.height) == (0, 1024)
    wide = subframe_around((639.5, 511.5), 5000, (1280, 1024), 4)
    assert (wide.x, wide.y, wide.width, wide.height) == (0, 0, 1280, 1024)
    odd = subframe_around((100.3, 200.7), 301, (1280, 1024), 3)
    assert odd.x % 3 == 0 and odd.y % 3 == 0 and odd.width % 6 == 0


def test_a_readout_knows_the_shape_of_its_frames():
    assert Readout(2).shape((1280, 1024)) == (512, 640)
    assert Readout(2, Subframe(0, 0, 400, 300)).shape((1280, 1024)) == (150, 200)


def _image_bytes(image: np.ndarray, kind: int, error: int = 0, text: bytes = b"") -> bytes:
    height, width = image.shape
    header = struct.pack("<11i", 1, error, 7, 8, 44, 2, kind, 2, width, height, 0)
    return header + (text if error else np.ascontiguousarray(image.T).tobytes())


def test_imagebytes_read_as_rows_and_columns():
    image = np.arange(12, dtype="<u2").reshape(3, 4) * 1000
    assert np.array_equal(image_from_bytes(_image_bytes(image, 8)), image)
    wide = np.arange(6, dtype="<i4").reshape(2, 3) - 3
    assert np.array_equal(image_from_bytes(_image_bytes(wide, 2)), wide)


def test_an_imagebytes_error_is_said():
    body = _image_bytes(np.zeros((2, 2), "<u2"), 8, error=1031, text=b"no image taken yet")
    with pytest.raises(CameraError, match="error 1031: no image taken yet"):
        image_from_bytes(body)
    with pytest.raises(CameraError, match="shorter than its 44-byte header"):
        image_from_bytes(b"\x01\x00")
