"""`donutguide align` run as a user runs it, on real frames."""

from __future__ import annotations

import gzip
import json
import shutil
import subprocess
import sys

import pytest
from astropy.table import Table

from donutguide import Reference, measure_shift
from donutguide.align.motion import Similarity, frame_centre
from tests.helpers import NITES_002


def _motion(row: dict, shape) -> Similarity:
    return Similarity(row["x"], row["y"], row["rotation"], row["scale"], frame_centre(shape))


def _align(*args, check_code=None):
    result = subprocess.run(
        [sys.executable, "-m", "donutguide.cli", "align", *map(str, args)],
        capture_output=True,
        text=True,
        check=False,
    )
    if check_code is not None:
        assert result.returncode == check_code, result.stderr
    return result


@pytest.mark.realdata
def test_the_microobservatory_night_drifts_as_its_pairs_say(real, tmp_path):
    folder = real / "microobservatory-hatp32"
    table_path = tmp_path / "night.json"
    result = _align(folder, "-o", table_path, "--jobs", "2", "--plot", tmp_path / "night.png")
    rows = json.loads(table_path.read_text())
    assert len(rows) == 142 and result.returncode in (0, 1)
    assert (tmp_path / "night.png").stat().st_size > 5000
    last = rows[-1]
    assert abs(last["x"] + 273) < 3 and abs(last["y"] - 17) < 3
    good = [r for r in rows if r["ok"]]
    assert len(good) >= 110
    # frame by frame: the table's motions, composed, match direct pairwise measurements
    shape = (500, 650)
    for a, b in zip(good[::15], good[1::15], strict=False):
        pair = measure_shift(a["file"], b["file"])
        if pair.ok:
            a_to_b = _motion(b, shape).after(_motion(a, shape).inverse())
            assert abs(a_to_b.x - pair.x) < 0.1 and abs(a_to_b.y - pair.y) < 0.1
            assert abs(a_to_b.rotation - pair.rotation) < 0.01


@pytest.mark.realdata
def test_a_mixed_folder_is_sorted_into_two_groups(real, tmp_path):
    for source in list((real / "nites-donuts").glob("*.fit")) + list(
        (real / "m13-banding").glob("*.fits")
    ):
        shutil.copy(source, tmp_path / source.name)
    table_path = tmp_path / "mixed.ecsv"
    result = _align(tmp_path, "-o", table_path, "--jobs", "1")
    table = Table.read(table_path, format="ascii.ecsv")
    assert len(set(table["group"])) == 2
    assert result.stderr.count("group ") >= 2
    nites = table[[name.endswith("002.fit") for name in table["file"]]][0]
    assert abs(nites["x"] - NITES_002[0]) < 0.15 and abs(nites["y"] - NITES_002[1]) < 0.15


def test_corrupt_and_truncated_files_are_rows_not_crashes(data, tmp_path):
    for k in (1, 2, 3):
        shutil.copy(data / f"J17490840-00{k}.fit.gz", tmp_path)
    clean_path = tmp_path / "clean.json"
    _align(tmp_path, "-o", clean_path, "--jobs", "1", check_code=0)
    clean = {r["file"]: r for r in json.loads(clean_path.read_text())}
    (tmp_path / "corrupt.fits").write_bytes(b"SIMPLE  =  nonsense" * 300)
    raw = gzip.decompress((data / "J17490840-002.fit.gz").read_bytes())
    (tmp_path / "truncated.fits").write_bytes(raw[: len(raw) // 2])
    mixed_path = tmp_path / "mixed.json"
    _align(tmp_path, "-o", mixed_path, "--jobs", "2", check_code=1)
    rows = {r["file"]: r for r in json.loads(mixed_path.read_text())}
    assert len(rows) == 5
    for name in ("corrupt.fits", "truncated.fits"):
        row = next(r for f, r in rows.items() if f.endswith(name))
        assert row["ok"] is False and name in row["reason"]
        assert row["x"] is None and row["rotation"] is None and row["scale"] is None
    for name, row in clean.items():
        assert rows[name]["ok"] and abs(rows[name]["x"] - row["x"]) < 1e-9


def test_aligned_frames_re_measure_to_within_five_hundredths(data, tmp_path):
    for k in (1, 2, 3):
        shutil.copy(data / f"J17490840-00{k}.fit.gz", tmp_path)
    out = tmp_path / "aligned"
    _align(tmp_path, "-o", tmp_path / "s.csv", "--write-aligned", out, "--jobs", "1", check_code=0)
    reference = Reference(data / "J17490840-001.fit.gz")
    files = sorted(out.glob("*.fits"))
    assert len(files) == 3
    for path in files:
        shift = reference.measure(path)
        assert shift.ok and abs(shift.x) <= 0.05 and abs(shift.y) <= 0.05, (path.name, shift)


def test_a_stacked_reference_and_table_formats(data, tmp_path):
    for k in (1, 2, 3):
        shutil.copy(data / f"J17490840-00{k}.fit.gz", tmp_path)
    _align(
        tmp_path, "-o", tmp_path / "s.ecsv", "--reference-stack", "3", "--jobs", "1", check_code=0
    )
    _align(tmp_path, "-o", tmp_path / "single.csv", "--jobs", "1", check_code=0)
    table = Table.read(tmp_path / "s.ecsv", format="ascii.ecsv")
    single = Table.read(tmp_path / "single.csv", format="ascii.csv")
    assert str(table["x"].unit) == "pix"
    # the stack is aligned on the first frame, and is less noisy than one frame
    assert abs(table["x"][0]) < 0.05 and abs(table["y"][0]) < 0.05
    assert abs(table["x"][1] - NITES_002[0]) < 0.15 and abs(table["y"][1] - NITES_002[1]) < 0.15
    assert table["sigma_x"][1] < single["sigma_x"][1]
    result = _align(tmp_path, "-o", tmp_path / "s.txt", "--jobs", "1")
    assert result.returncode != 0 and ".ecsv, .csv or .json" in (result.stderr + result.stdout)
