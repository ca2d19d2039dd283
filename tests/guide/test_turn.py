"""The guider logs the field's turn and scale per frame and says when it turned too far."""

from __future__ import annotations

import math

import numpy as np
import pytest

from donutguide.frames import Frame
from donutguide.guide import Calibration, Guider, Store
from donutguide.guide.events import Alert
from donutguide.guide.references import ReferenceLibrary
from donutguide.guide.turn import TurnWatch
from donutguide.mounts import MountModel, SimulatedMount
from donutguide.settings import ControlSettings, GuideSettings
from donutguide.sim import Detector, Gaussian, Stars, random_stars, render

SHAPE = (384, 384)
SKY = 1000.0


def _turned(stars: Stars, degrees: float, scale: float = 1.0) -> Stars:
    """The stars turned by ``degrees`` and scaled about the frame centre (rendered there)."""
    cx, cy = 0.5 * (SHAPE[1] - 1), 0.5 * (SHAPE[0] - 1)
    angle = math.radians(degrees)
    x, y = stars.x - cx, stars.y - cy
    return Stars(
        cx + 0.3 + scale * (x * math.cos(angle) - y * math.sin(angle)),
        cy - 0.2 + scale * (x * math.sin(angle) + y * math.cos(angle)),
        stars.flux,
    )


def _night(tmp_path, turns, scale=1.0):
    """Guide rendered frames turned by ``turns`` (deg); return the log's rows and the alerts."""
    rng = np.random.default_rng(7)
    detector = Detector(SHAPE, read_noise=10.0, seed=3)
    stars = random_stars(SHAPE, 120, rng, flux=(1e4, 3e5), margin=-20.0)
    psf = Gaussian(3.0)
    mount = SimulatedMount(MountModel(declination=30.0))
    calibration = Calibration.from_optics(
        plate_scale=1.0, angle=0.0, guide_rates=mount.guide_rates(), declination=30.0
    )
    settings = GuideSettings(
        ControlSettings(max_rotation=0.5), cadence=10.0, measure={"refine": "pixels"}
    )
    store = Store(tmp_path / "guide.sqlite")
    guider = Guider(mount, calibration, store, ReferenceLibrary(tmp_path / "refs"), settings)
    heard = []
    guider.events.subscribe(heard.append)
    header = {"OBJECT": "turning field", "PIERSIDE": "WEST"}
    for number, degrees in enumerate((0.0, *turns)):
        image = render(detector, _turned(stars, degrees, scale), psf, rng, sky=SKY)
        guider.step(Frame(image, header, f"f{number:02d}.fits"), 10.0 * number, 5.0)
    said = [e.message for e in heard if isinstance(e, Alert) and "turned" in e.message]
    frames = [row for row in store.rows("frames") if row["reason"] != "reference"]
    return frames, said, store


def test_a_turning_field_is_logged_to_a_hundredth_of_a_degree_and_said_once(tmp_path):
    turns = (0.1, 0.25, 0.4, 0.6, 0.7, 0.8, 0.9)
    frames, said, store = _night(tmp_path, turns)
    assert [row["ok"] for row in frames] == [1] * len(turns)
    errors = [row["rotation"] - truth for row, truth in zip(frames, turns, strict=True)]
    assert max(abs(e) for e in errors) < 0.01, errors
    assert all(abs(row["scale"] - 1.0) < 3e-4 for row in frames)
    assert len(said) == 1 and "f04.fits" in said[0] and "past the limit of 0.5 deg" in said[0], said
    logged = [row["message"] for row in store.rows("events") if "turned" in row["message"]]
    assert logged == said


def test_a_field_that_does_not_turn_is_not_said_to(tmp_path):
    frames, said, _ = _night(tmp_path, (0.0,) * 5)
    assert all(row["ok"] and abs(row["rotation"]) < 0.01 for row in frames)
    assert said == []


def test_the_turn_is_said_past_each_doubling_and_when_it_comes_back():
    watch = TurnWatch(0.5)
    said = [watch.check("f", turn) for turn in (0.2, 0.6, 0.55, 0.9, 1.1, 1.05, 2.2, 0.3)]
    assert [bool(s) for s in said] == [False, True, False, False, True, False, True, True]
    assert "past 2x the limit" in said[4] and "past 4x the limit" in said[6]
    assert "back within the limit of 0.5 deg" in said[7]
    assert not any(TurnWatch(0.0).check("f", turn) for turn in (1.0, 10.0, -90.0))


def test_a_turn_wavering_about_the_limit_is_said_once():
    watch = TurnWatch(0.5)
    said = [watch.check("f", turn) for turn in (0.49, 0.51, 0.49, 0.52, 0.48, -0.51)]
    assert sum(bool(s) for s in said) == 1


@pytest.mark.parametrize("limit", [-0.1, math.nan, math.inf])
def test_a_limit_that_is_not_a_turn_is_refused(limit):
    with pytest.raises(ValueError, match="limit must be a number of degrees"):
        TurnWatch(limit)
