"""The simulated night, as the README's main job runs it."""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys

import pytest


def _demo(tmp_path, *args):
    result = subprocess.run(
        [sys.executable, "-m", "donutguide.cli", "demo", "--json", "--out", str(tmp_path), *args],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def test_the_default_night_is_held_to_a_few_hundredths(tmp_path):
    """Drift 3.8 px/h, +-1 px periodic error over 8 min, 20 s + 5 s, FWHM 3, 2.5 h."""
    summary = _demo(tmp_path)
    assert summary["frames"] >= 280
    assert summary["guided_rms_px"] <= 0.15
    assert summary["unguided_rms_px"] >= 5 * summary["guided_rms_px"]
    assert (tmp_path / "default" / "positions.png").stat().st_size > 10_000
    connection = sqlite3.connect(tmp_path / "default" / "guide.sqlite")
    frames = connection.execute("SELECT COUNT(*) FROM frames").fetchone()[0]
    assert frames == summary["guided_frames"] + 1  # and the reference
    rejected = connection.execute("SELECT COUNT(*) FROM frames WHERE ok = 0").fetchone()[0]
    # the cloud passage (0.5 % of the light for 5 min) is measured by the stars, its
    # thick minute (0.05 %) refused; the store and the summary count the refusals
    # alike, and the true motion (not the measured one) stays held through it
    assert rejected == summary["rejected"] > 0
    assert summary["guided_true_rms_px"] <= 0.15


@pytest.fixture(scope="module")
def nites(tmp_path_factory):
    """The paper's Fig. 10 case: +-6 px periodic error, 4-minute period, 30 s frames."""
    return _demo(tmp_path_factory.mktemp("nites"), "--night", "nites", "--compare-pid")


def test_the_nites_night_beats_a_plain_pid(nites):
    assert nites["plain_pid_rms_px"] > 2 * nites["guided_rms_px"]
    assert nites["unguided_rms_px"] > 5 * nites["guided_rms_px"]


def test_the_nites_night_is_held_within_a_pixel(nites):
    assert nites["guided_rms_px"] <= 1.0


def test_an_unknown_night_is_refused(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "donutguide.cli", "demo", "--night", "moon", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 2 and "no night 'moon'" in result.stderr


def test_sigterm_stops_the_demo_cleanly_with_what_was_done(tmp_path):
    import signal
    import time

    process = subprocess.Popen(
        [sys.executable, "-m", "donutguide.cli", "demo", "--out", str(tmp_path), "--hours", "3"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        time.sleep(12)
        process.send_signal(signal.SIGTERM)
        _, error = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130
    assert "stopped; guided so far" in error and "Traceback" not in error
