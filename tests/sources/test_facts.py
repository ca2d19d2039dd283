"""One exposure's facts, read once from its header, and the one rule for "the same field"."""

from __future__ import annotations

import json

import numpy as np
import pytest
from astropy.io import fits

from donutguide.align import group_frames
from donutguide.sources.facts import FrameFacts, frame_facts
from donutguide.sources.headers import HeaderKeywords


def test_the_facts_of_a_nina_style_header():
    facts = frame_facts(
        {
            "DATE-OBS": "2024-05-01T21:03:04.5",
            "EXPTIME": 30,
            "FILTER": "V ",
            "OBJECT": "M13",
            "XBINNING": 2.0,
            "PIERSIDE": "West",
            "OBJCTDEC": "+36 27 35",
            "IMAGETYP": "Light Frame",
            "XORGSUBF": 512,
            "YORGSUBF": 256,
        }
    )
    assert facts.start == pytest.approx(1714597384.5)
    assert facts.exposure == 30.0
    assert (facts.filter, facts.field, facts.binning, facts.pier_side) == ("V", "M13", 2, "west")
    assert facts.declination == pytest.approx(36 + 27 / 60 + 35 / 3600)
    assert facts.image_type == "light"
    assert facts.origin == (512, 256)


def test_unknown_or_odd_values_are_left_unknown():
    assert frame_facts(None) == FrameFacts()
    odd = frame_facts({"XBINNING": "junk", "PIERSIDE": "?", "EXPTIME": -1, "DATE-OBS": "x"})
    assert (odd.binning, odd.pier_side, odd.exposure, odd.start) == (1, "", None, None)


@pytest.mark.parametrize(
    ("header", "start"),
    [
        ({"DATE-OBS": "2024-01-01T01:00:00+0100"}, 1704067200.0),  # local time, an hour east
        ({"DATE-OBS": "2023-12-31T23:00:00-01:00"}, 1704067200.0),
        ({"MJD-OBS": 60310.0}, 1704067200.0),
        ({"JD": 2460310.5}, 1704067200.0),
    ],
)
def test_start_times_with_an_offset_or_only_a_julian_date(header, start):
    assert frame_facts(header).start == pytest.approx(start, abs=1e-3)


def test_the_camera_softwares_own_keywords_are_read():
    keywords = HeaderKeywords(field="TARGET", pier_side="SIDE", declination="DEC_DEG")
    facts = frame_facts({"TARGET": "NGC 7000", "SIDE": "EAST", "DEC_DEG": 44.3}, keywords)
    assert (facts.field, facts.pier_side, facts.declination) == ("NGC 7000", "east", 44.3)


def test_the_aligner_groups_frames_by_the_guiders_reference_key_less_the_pier_side(tmp_path):
    image = np.zeros((8, 10), np.float32)
    headers = {
        "a.fits": {"OBJECT": "F", "XBINNING": 2.0, "PIERSIDE": "WEST"},
        "b.fits": {"OBJECT": "F", "XBINNING": "2", "PIERSIDE": "EAST"},  # after a flip
        "c.fits": {"OBJECT": "F", "XBINNING": 1, "PIERSIDE": "EAST"},  # binned otherwise
    }
    for name, header in headers.items():
        fits.PrimaryHDU(image, fits.Header(header)).writeto(tmp_path / name)
    groups, bad = group_frames(sorted(tmp_path.glob("*.fits")))
    assert not bad
    assert [[m.path.name for m in g.members] for g in groups] == [["a.fits", "b.fits"], ["c.fits"]]
    guide_key = frame_facts(headers["a.fits"]).reference_key(image.shape)
    assert json.loads(groups[0].key) == dict(guide_key, pier_side="")
    assert groups[0].label == "field F, filter (none), bin 2, 10x8"


def test_an_aligned_groups_label_names_its_sub_frame_origin(tmp_path):
    image = np.zeros((8, 10), np.float32)
    for name, x in (("a.fits", 1), ("b.fits", 101)):
        header = fits.Header({"OBJECT": "F", "XORGSUBF": x, "YORGSUBF": 7})
        fits.PrimaryHDU(image, header).writeto(tmp_path / name)
    groups, _ = group_frames(sorted(tmp_path.glob("*.fits")))
    labels = [g.label for g in groups]
    assert labels == [
        "field F, filter (none), bin 1, 10x8, at (1, 7)",
        "field F, filter (none), bin 1, 10x8, at (101, 7)",
    ]
