"""`donutguide align` over a meridian flip: one reference for the frames before and after it."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from astropy.io import fits

from donutguide.align.motion import Similarity
from donutguide.align.run import Row, motion, stacked_reference
from donutguide.align.series import group_frames
from donutguide.measure.shift import frame_centre
from donutguide.sim import Detector, Gaussian, random_stars, render
from donutguide.sim.field import Stars
from tests.align.stars import bright_inner, star_positions

SHAPE = (384, 448)
CENTRE = frame_centre(SHAPE)
# each frame's motion against the first (x, y at the centre, degrees); the last three after
# the flip, turned by half a turn give or take a few tenths of a degree on either side of 180
TRUTH = [
    (0.0, 0.0, 0.0),
    (2.3, -1.4, 0.2),
    (-3.1, 2.2, -0.15),
    (4.2, -3.3, 180.2),
    (-2.5, 1.7, 179.85),
    (1.1, 3.9, -179.7),
]
SIDES = ["EAST"] * 3 + ["WEST"] * 3
X_BOUND, TURN_BOUND = 0.01, 0.003  # the bounds set for a turn of any size, 180 degrees included


def _turn_error(measured: float, truth: float) -> float:
    """Degrees between two turns, whatever whole turns they are written with."""
    return abs((measured - truth + 180.0) % 360.0 - 180.0)


@pytest.fixture(scope="module")
def series(tmp_path_factory):
    """Six frames of one field in a folder, the last three after the flip."""
    folder = tmp_path_factory.mktemp("flip")
    rng = np.random.default_rng(11)
    stars = random_stars(SHAPE, 400, rng, flux=(5e3, 2e5), margin=-40.0)
    frames = []
    for k, (x, y, rotation) in enumerate(TRUTH):
        moved = Similarity(x, y, rotation, 1.0, CENTRE).apply(np.column_stack([stars.x, stars.y]))
        data = render(Detector(SHAPE), Stars(*moved.T, stars.flux), Gaussian(3.2), rng, sky=250.0)
        header = fits.Header({"OBJECT": "F", "DATE-OBS": f"2026-01-01T0{k}:00:00"})
        header["PIERSIDE"] = SIDES[k]
        fits.PrimaryHDU(data, header).writeto(folder / f"f{k}.fits")
        frames.append(data)
    return folder, frames, stars


def _align(*args):
    command = [sys.executable, "-m", "donutguide.cli", "align", *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, check=False)


@pytest.fixture(scope="module")
def aligned(series, tmp_path_factory):
    """The CLI run once over the whole night: the rows and the folder of aligned frames."""
    folder, _, _ = series
    out = tmp_path_factory.mktemp("flip-out")
    result = _align(
        folder, "-o", out / "s.json", "--refine", "pixels", "--write-aligned", out / "aligned",
        "--jobs", "1",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    return json.loads((out / "s.json").read_text()), out / "aligned", result.stderr


def test_every_frame_of_the_night_is_measured_against_the_one_reference(aligned):
    rows, _, stderr = aligned
    assert len(rows) == len(TRUTH)
    assert len({row["group"] for row in rows}) == 1, stderr  # both pier sides: one group
    for row, (x, y, rotation) in zip(rows, TRUTH, strict=True):
        assert row["ok"], row
        assert abs(row["x"] - x) < X_BOUND and abs(row["y"] - y) < X_BOUND, row
        assert _turn_error(row["rotation"], rotation) < TURN_BOUND, row
        assert -180.0 < row["rotation"] <= 180.0, row  # one way of writing each turn
        assert abs(row["scale"] - 1.0) < 1e-4, row


def test_the_rows_compose_across_the_flip(aligned):
    """Frame to frame from two rows: the small turn between them, whichever way 180 is written."""
    rows, _, _ = aligned
    maps = [motion(Row(**row), SHAPE) for row in rows]
    for a, b in ((3, 4), (4, 5), (3, 5), (1, 4), (2, 5)):
        measured = maps[b].after(maps[a].inverse())
        truth = Similarity(*TRUTH[b], 1.0, CENTRE).after(
            Similarity(*TRUTH[a], 1.0, CENTRE).inverse()
        )
        assert abs(measured.x - truth.x) < 2 * X_BOUND, (a, b, measured, truth)
        assert abs(measured.y - truth.y) < 2 * X_BOUND, (a, b, measured, truth)
        assert _turn_error(measured.rotation, truth.rotation) < 2 * TURN_BOUND, (a, b)
        assert abs(measured.rotation) < 0.6 or abs(measured.rotation) > 179.0


def test_aligned_frames_after_the_flip_put_the_stars_back(series, aligned):
    _, frames, stars = series
    _, folder, _ = aligned
    targets = bright_inner(stars, SHAPE)
    reference_positions = star_positions(frames[0].astype(float), targets)
    for k in range(len(TRUTH)):
        with fits.open(folder / f"f{k}-aligned.fits") as hdus:
            data = hdus[0].data.astype(float)
            assert _turn_error(-hdus[0].header["DG_ROT"], TRUTH[k][2]) < TURN_BOUND
        error = np.hypot(*(star_positions(data, targets) - reference_positions).T)
        assert np.median(error) < 0.05 and error.max() < 0.2, (k, error)


def test_a_stack_of_frames_from_both_sides_of_the_flip_undoes_each_turn(series):
    folder, frames, stars = series
    groups, _ = group_frames(sorted(folder.glob("*.fits")))
    assert len(groups) == 1
    stacked = stacked_reference(groups[0].members, len(TRUTH), {"refine": "pixels"})
    targets = bright_inner(stars, SHAPE)
    error = np.hypot(*(star_positions(stacked, targets) - star_positions(frames[0], targets)).T)
    assert np.median(error) < 0.05 and error.max() < 0.2, error


@pytest.mark.parametrize("degrees", [179.9, 180.0, 180.1])
def test_a_half_turn_is_the_same_map_whichever_way_it_is_written(degrees):
    written = Similarity(1.5, -2.0, degrees, 1.0, CENTRE)
    other = Similarity(1.5, -2.0, degrees - 360.0, 1.0, CENTRE)
    points = np.array([[0.0, 0.0], [447.0, 383.0], [100.0, 300.0]])
    assert np.allclose(written.apply(points), other.apply(points), atol=1e-9)
    back = written.after(other.inverse())
    assert abs(back.x) < 1e-9 and abs(back.y) < 1e-9 and _turn_error(back.rotation, 0.0) < 1e-9
    # read back from its matrix, the turn is the same one within (-180, 180]
    assert _turn_error(written.about(CENTRE).rotation, degrees) < 1e-9
    assert -180.0 < written.about(CENTRE).rotation <= 180.0
