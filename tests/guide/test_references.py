"""The reference library: a corrupt file is set aside and said, never used or fatal."""

from __future__ import annotations

import json

import numpy as np
import pytest

from donutguide.guide.references import ReferenceLibrary

KEY = {"field": "F", "filter": "V", "binning": "1", "shape": [40, 50], "pier_side": ""}


@pytest.fixture
def stored(tmp_path):
    said: list[str] = []
    library = ReferenceLibrary(tmp_path / "references", on_problem=said.append)
    image = np.arange(2000, dtype=np.float32).reshape(40, 50)
    path = library.save(KEY, image)
    return library, path, image, said


def test_a_kept_reference_loads_as_saved(stored):
    library, _, image, said = stored
    np.testing.assert_array_equal(library.load(KEY), image)
    assert said == []


def _corrupt_truncated(path):
    path.write_bytes(path.read_bytes()[:200])


def _corrupt_flipped(path):
    content = bytearray(path.read_bytes())
    content[-100] ^= 0xFF  # one pixel changed: still loads, wrong checksum
    path.write_bytes(bytes(content))


def _corrupt_shape(path):
    np.save(path, np.zeros((3, 3), dtype=np.float32))


def _corrupt_pickle(path):
    np.save(path, np.array([{"a": 1}], dtype=object), allow_pickle=True)


@pytest.mark.parametrize(
    ("corrupt", "said_part"),
    [
        (_corrupt_truncated, "it does not load"),
        (_corrupt_flipped, "do not match the checksum"),
        (_corrupt_shape, "shape (3, 3), not a (40, 50) image"),
        (_corrupt_pickle, "it does not load"),
    ],
)
def test_a_corrupt_reference_is_set_aside_and_said(stored, corrupt, said_part):
    library, path, _, said = stored
    corrupt(path)
    assert library.load(KEY) is None
    assert not path.exists()
    assert len(list(path.parent.glob("*.corrupt-*.npy"))) == 1
    assert len(said) == 1 and said_part in said[0] and "field F, filter V" in said[0]
    assert library.load(KEY) is None and len(said) == 1  # gone: nothing more to say


def test_an_index_from_before_checksums_still_loads(stored):
    library, path, image, said = stored
    path.with_suffix(".json").write_text(json.dumps(KEY))
    np.testing.assert_array_equal(library.load(KEY), image)
    assert said == []
