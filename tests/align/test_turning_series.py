"""`donutguide align` on a turning field: the table, the stacked reference, the aligned frames."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from astropy.io import fits
from astropy.table import Table

from donutguide import Reference
from donutguide.align.motion import Similarity
from donutguide.align.run import Row, motion, stacked_reference
from donutguide.align.series import group_frames
from donutguide.measure.shift import frame_centre
from donutguide.sim import Detector, Gaussian, random_stars, render
from donutguide.sim.field import Stars
from tests.align.stars import bright_inner, star_positions

SHAPE = (384, 448)
CENTRE = frame_centre(SHAPE)
# each frame's motion against the first: (x, y) at the centre, degrees, scale
TRUTH = [
    (0.0, 0.0, 0.0, 1.0),
    (3.4, -2.2, 0.35, 1.0015),
    (-5.1, 4.6, -0.45, 0.9985),
    (8.2, 1.3, 0.25, 1.0),
]
OLD_COLUMNS = ["file", "group", "time", "exposure", "filter", "x", "y", "ok", "reason"]


def _field(seed: int = 5):
    rng = np.random.default_rng(seed)
    stars = random_stars(SHAPE, 260, rng, flux=(5e3, 2e5), margin=-40.0)
    frames = []
    for x, y, rotation, scale in TRUTH:
        moved = Similarity(x, y, rotation, scale, CENTRE).apply(np.column_stack([stars.x, stars.y]))
        seen = Stars(moved[:, 0], moved[:, 1], stars.flux)
        frames.append(render(Detector(SHAPE), seen, Gaussian(3.2), rng, sky=250.0))
    return frames, stars


def _other_field(seed: int = 99) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return render(Detector(SHAPE), random_stars(SHAPE, 200, rng), Gaussian(3.2), rng)


@pytest.fixture(scope="module")
def series(tmp_path_factory):
    """The frames as multi-extension files: another field first, the frame in 'SCI'."""
    folder = tmp_path_factory.mktemp("turning")
    frames, stars = _field()
    decoy = _other_field()
    for k, data in enumerate(frames):
        header = fits.Header({"OBJECT": "T", "DATE-OBS": f"2026-01-01T00:0{k}:00"})
        hdus = fits.HDUList(
            [fits.PrimaryHDU(decoy, header), fits.ImageHDU(data, header, name="SCI")]
        )
        hdus.writeto(folder / f"t{k}.fits")
    return folder, frames, stars


def _align(*args):
    command = [sys.executable, "-m", "donutguide.cli", "align", *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, check=False)


def test_the_table_holds_each_frames_turn_and_scale(series, tmp_path):
    folder, _, _ = series
    out = tmp_path / "s.ecsv"
    result = _align(folder, "-o", out, "--hdu", "SCI", "--refine", "pixels", "--jobs", "1")
    assert result.returncode == 0, result.stderr
    table = Table.read(out, format="ascii.ecsv")
    assert table.colnames[: len(OLD_COLUMNS)] == OLD_COLUMNS  # older readers keep working
    assert str(table["rotation"].unit) == "deg"
    for row, (x, y, rotation, scale) in zip(table, TRUTH, strict=True):
        assert abs(row["x"] - x) < 0.02 and abs(row["y"] - y) < 0.02, row
        assert abs(row["rotation"] - rotation) < 0.005 and abs(row["scale"] - scale) < 1e-4
    csv = tmp_path / "s.csv"
    _align(folder, "-o", csv, "--hdu", "SCI", "--refine", "pixels", "--jobs", "1")
    assert Table.read(csv, format="ascii.csv").colnames == table.colnames


def test_aligned_frames_of_the_measured_hdu_put_turned_stars_back(series, tmp_path):
    folder, frames, stars = series
    out = tmp_path / "aligned"
    result = _align(
        folder, "-o", tmp_path / "s.json", "--hdu", "SCI", "--refine", "pixels",
        "--write-aligned", out, "--jobs", "1",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    rows = json.loads((tmp_path / "s.json").read_text())
    targets = bright_inner(stars, SHAPE)
    reference_positions = star_positions(frames[0].astype(float), targets)
    for k, row in enumerate(rows):
        aligned = fits.getdata(out / f"t{k}-aligned.fits").astype(float)
        with fits.open(out / f"t{k}-aligned.fits") as hdus:
            assert abs(hdus[0].header["DG_ROT"] + TRUTH[k][2]) < 0.005
        positions = star_positions(aligned, targets)
        error = np.hypot(*(positions - reference_positions).T)
        # stars back where the reference has them, not the other field's HDU
        assert np.median(error) < 0.05 and error.max() < 0.2, (k, row, error)


def test_a_stacked_reference_undoes_each_frames_turn(series):
    folder, frames, stars = series
    groups, _ = group_frames(sorted(folder.glob("*.fits")))
    options = {"hdu": "SCI", "refine": "pixels"}
    stacked = stacked_reference(groups[0].members, len(TRUTH), options)
    assert np.isfinite(stacked).all()
    targets = bright_inner(stars, SHAPE)
    error = np.hypot(*(star_positions(stacked, targets) - star_positions(frames[0], targets)).T)
    assert np.median(error) < 0.05 and error.max() < 0.2
    # a turned frame measured against the stack: the turn against the first frame
    shift = Reference(stacked, refine="pixels").measure(frames[2])
    assert shift.ok and abs(shift.rotation - TRUTH[2][2]) < 0.005


def test_a_rows_motion_is_given_at_the_frame_centre_whatever_window_was_measured(series):
    from donutguide.align.run import _measure, _start
    from donutguide.align.series import Member

    folder, frames, _ = series
    x, y, rotation, _ = TRUTH[2]
    rows = []
    for region in (None, (20, 300, 60, 400)):
        _start(frames[0], {"hdu": "SCI", "refine": "pixels", "region": region})
        rows.append(_measure(Member(folder / "t2.fits"), "T"))
    for row in rows:
        assert abs(row.x - x) < 0.02 and abs(row.y - y) < 0.02, row
        assert abs(row.rotation - rotation) < 0.005
    assert motion(rows[1], SHAPE) == Similarity(
        rows[1].x, rows[1].y, rows[1].rotation, rows[1].scale, CENTRE
    )
    assert isinstance(rows[0], Row)
