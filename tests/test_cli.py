"""The command line, run as a user runs it."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import pytest

from tests.helpers import NITES_002


def _run(*args: str) -> subprocess.CompletedProcess:
    environment = {**os.environ, "COLUMNS": "250"}  # a wide terminal: one line per row
    return subprocess.run(
        [sys.executable, "-m", "donutguide.cli", *args],
        capture_output=True,
        text=True,
        check=False,
        env=environment,
    )


def test_measure_prints_a_table_of_shifts(data):
    result = _run("measure", str(data / "J17490840-001.fit.gz"), str(data / "J17490840-002.fit.gz"))
    assert result.returncode == 0, result.stderr
    row = next(line for line in result.stdout.splitlines() if "002" in line)
    x, y = (float(v) for v in re.findall(r"[+-]\d+\.\d+", row))
    assert abs(x - NITES_002[0]) < 0.15 and abs(y - NITES_002[1]) < 0.15
    assert "yes" in row
    assert "turn" not in result.stdout  # the field did not turn: no columns for it


@pytest.mark.realdata
def test_measure_shows_the_turn_of_a_field_that_turned(real):
    """The MicroObservatory night turns by -0.57 degrees from its first frame to its last."""
    frames = sorted((real / "microobservatory-hatp32").glob("*.FITS.gz"))
    result = _run("measure", str(frames[0]), str(frames[-1]))
    assert result.returncode == 0, result.stderr
    assert "turn (°)" in result.stdout and "scale" in result.stdout
    row = next(line for line in result.stdout.splitlines() if frames[-1].name in line)
    turn = float(re.findall(r"[+-]\d+\.\d+", row)[2])  # after x and y
    assert abs(turn + 0.57) < 0.01, row


def test_measure_json_and_a_bad_frame_among_good_ones(data, tmp_path):
    bad = tmp_path / "bad.fits"
    bad.write_bytes(b"not a fits file" * 100)
    result = _run(
        "measure",
        str(data / "J17490840-001.fit.gz"),
        str(data / "J17490840-003.fit.gz"),
        str(bad),
        "--json",
    )
    assert result.returncode == 1
    rows = json.loads(result.stdout)["frames"]
    assert rows[0]["ok"] is True and abs(rows[0]["x"] - 2.25) < 0.1
    assert rows[1]["ok"] is False and "bad.fits" in rows[1]["reason"]
    assert rows[1]["x"] is None


def test_an_unreadable_reference_is_one_clear_line(tmp_path):
    result = _run("measure", str(tmp_path / "missing.fits"), str(tmp_path / "other.fits"))
    assert result.returncode == 2
    assert "no such file" in result.stderr
    assert "Traceback" not in result.stderr


def test_help_lists_the_commands():
    result = _run("--help")
    assert result.returncode == 0 and "measure" in result.stdout
