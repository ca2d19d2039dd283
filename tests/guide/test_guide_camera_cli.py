"""`donutguide guide --camera` exposing the real INDI CCD simulator, as a user runs it.

The mount is a dry run (nothing is pulsed): what is shown is the camera side, the
frames the guider exposes itself, saved within their budget, and the PHD2 server's
camera methods answered from the camera.
"""

from __future__ import annotations

import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from astropy.io import fits

from tests.indi_sky import CCD, indi_sky
from tests.serve.phd2_wire import call_once

pytestmark = pytest.mark.indi


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _config(folder: Path) -> Path:
    path = folder / "observatory.toml"
    path.write_text(
        """
[mount]
backend = "none"

[camera]
plate_scale = 1.19
exposure = 0.5
binning = 2
save_frames = true
keep_mb = 2.0

[run]
folder = "run"
cadence = 1.5
monitor_port = 0
""",
        encoding="utf-8",
    )
    return path


def _frames(database: Path) -> int:
    if not database.exists():
        return 0
    with sqlite3.connect(database, timeout=10) as connection:
        try:
            return connection.execute("SELECT count(*) FROM frames").fetchone()[0]
        except sqlite3.OperationalError:
            return 0


def _wait(test, what: str, process, log: Path, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not test():
        assert process.poll() is None, log.read_text()
        assert time.monotonic() < deadline, f"{what}:\n{log.read_text()}"
        time.sleep(0.2)


def test_guide_exposes_the_camera_and_answers_phd2_from_it(tmp_path):
    port = _free_port()
    with indi_sky() as sky:
        sky.camera.close()  # the guider connects on its own
        config = _config(tmp_path)
        log = tmp_path / "guide.out"
        camera = f"indi:{CCD}@{sky.server.address}"
        command = [sys.executable, "-m", "donutguide.cli", "guide", "--config", str(config)]
        command += ["--camera", camera, "--phd2-port", str(port)]
        with open(log, "wb") as out:
            process = subprocess.Popen(
                command, stdout=out, stderr=subprocess.STDOUT, env={**os.environ}
            )
        database = tmp_path / "run" / "guide.sqlite"
        try:
            _wait(lambda: _frames(database) >= 3, "three frames", process, log)
            assert call_once(port, "get_exposure")["result"] == 500
            assert call_once(port, "get_camera_binning")["result"] == 2
            assert call_once(port, "get_camera_frame_size")["result"] == [640, 512]
            assert call_once(port, "set_exposure", [800])["result"] == 0
            assert call_once(port, "get_exposure")["result"] == 800
            assert call_once(port, "loop")["result"] == 0
            assert call_once(port, "get_app_state")["result"] == "Looping"
            count = _frames(database)
            _wait(lambda: _frames(database) >= count + 8, "frames while looping", process, log)
            star = call_once(port, "find_star")["result"]
            assert star is not None and 0 <= star[0] < 640 and 0 <= star[1] < 512
        finally:
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
                process.wait(timeout=30)
    output = log.read_text()
    assert process.returncode == 0, output
    assert f"exposing INDI {CCD}" in output
    saved = sorted((tmp_path / "run" / "camera").glob("*.fits"))
    assert 2 <= len(saved) < _frames(database)  # the oldest were deleted: 2 MB kept
    assert sum(path.stat().st_size for path in saved) <= 2 * 2**20
    header = fits.getheader(saved[-1])
    assert header["EXPTIME"] == 0.8 and header["XBINNING"] == 2
    assert fits.getdata(saved[-1]).shape == (512, 640)
