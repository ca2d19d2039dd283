"""What a user expects of a long `donutguide align` run: progress, exact times, Ctrl-C."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest
from astropy.io import fits
from astropy.time import Time

from tests.helpers import rendered_pair, run_cli


@pytest.fixture
def long_night(data, tmp_path):
    """120 real frames (the three bundled ones, copied under new names)."""
    folder = tmp_path / "night"
    folder.mkdir()
    sources = sorted(data.glob("J17490840-00*.fit.gz"))
    for k in range(120):
        shutil.copy(sources[k % 3], folder / f"frame-{k:03d}.fit.gz")
    return folder


def _interruptible() -> None:
    """Ctrl-C as a terminal gives it: a test run started in the background inherits an
    ignored SIGINT, which Python then leaves ignored in the child."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_ctrl_c_during_align_keeps_a_partial_table_and_says_so(long_night, tmp_path, jobs):
    table = tmp_path / "partial.json"
    command = [sys.executable, "-m", "donutguide.cli", "align", str(long_night), "-o", str(table)]
    with subprocess.Popen(
        [*command, "--jobs", jobs],
        stderr=subprocess.PIPE,
        text=True,
        env=os.environ.copy(),
        preexec_fn=_interruptible,
    ) as process:
        try:
            for line in process.stderr:
                if line.startswith("measured 25 of 120 frames"):
                    process.send_signal(signal.SIGINT)
                    break
            rest = process.stderr.read()
            process.wait(timeout=120)
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
    assert process.returncode == 130, rest
    assert "Traceback" not in rest and "KeyboardInterrupt" not in rest
    assert f"of 120 frames measured; the table of those is in {table}" in rest
    rows = json.loads(table.read_text())
    assert 25 <= len(rows) < 120
    assert len({row["file"] for row in rows}) == len(rows)


def test_a_log_file_gets_progress_lines(long_night, tmp_path):
    result = run_cli("align", long_night, "-o", tmp_path / "t.ecsv", "--jobs", "2")
    assert result.returncode == 0, result.stderr
    for count in (25, 50, 75, 100):
        assert f"measured {count} of 120 frames" in result.stderr


def test_align_times_come_from_date_obs_to_the_millisecond(tmp_path):
    reference, frame, _ = rendered_pair((1.2, -0.7), seed=1)
    stamps = ["2024-05-01T21:03:04.123", "2024-05-01T21:03:34.987"]
    for k, (image, stamp) in enumerate(zip((reference, frame), stamps, strict=True)):
        header = fits.Header()
        header["DATE-OBS"] = stamp
        header["MJD-OBS"] = round(Time(stamp).mjd, 3)  # 3 decimals: 86 s
        fits.PrimaryHDU(image.astype(np.float32), header=header).writeto(tmp_path / f"f{k}.fits")
    split = fits.Header([("DATE-OBS", "2024-05-01"), ("UT-OBS", "21:04:00.250")])
    fits.PrimaryHDU(frame.astype(np.float32), header=split).writeto(tmp_path / "f2.fits")
    table = tmp_path / "t.json"
    result = run_cli("align", *(tmp_path / f"f{k}.fits" for k in range(3)), "-o", table)
    assert result.returncode == 0, result.stderr
    times = [row["time"] for row in json.loads(table.read_text())]
    expected = [Time(s).mjd for s in [*stamps, "2024-05-01T21:04:00.250"]]
    assert np.allclose(times, expected, rtol=0, atol=1e-3 / 86400)  # a millisecond
