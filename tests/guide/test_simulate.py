"""`donutguide guide --simulate`: the whole folder-guiding path with no hardware."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
from astropy.io import fits

from tests.guide.simulated import SimulatedGuiding
from tests.helpers import run_cli


def test_the_simulated_camera_saves_frames_that_are_guided_and_sigterm_stops_cleanly(tmp_path):
    with SimulatedGuiding(tmp_path, 1.0, "--phd2-port", "0") as guiding:
        guiding.wait_for(8, timeout=120)
        assert guiding.stop() == 0
    output = guiding.output()
    assert "stopped:" in output and "Traceback" not in output
    frames = sorted((tmp_path / "run" / "frames").glob("sim-*.fits"))
    assert len(frames) >= 8
    with fits.open(frames[0]) as hdul:
        header = hdul[0].header
        assert hdul[0].data.shape == (256, 256)
        assert header["IMAGETYP"] == "LIGHT" and header["EXPTIME"] == 0.8
        assert header["DATE-OBS"].startswith("20")
    rows = guiding.rows("SELECT x, y, ok FROM frames WHERE x IS NOT NULL")
    xy = np.array([(x, y) for x, y, ok in rows if ok])
    assert len(xy) >= 6
    assert np.abs(xy).max() < 0.5  # held: the simulated drift is ~0.001 px/s
    pulses = guiding.rows("SELECT COUNT(*) FROM corrections WHERE sent_ms > 0")
    assert pulses[0][0] > 0


def test_ctrl_c_stops_the_simulation_cleanly(tmp_path):
    with SimulatedGuiding(tmp_path, 1.0, "--phd2-port", "0") as guiding:
        guiding.wait_for(3, timeout=120)
        guiding.process.send_signal(signal.SIGINT)
        assert guiding.process.wait(timeout=30) == 0
    assert "stopped:" in guiding.output()


def test_listening_beyond_this_computer_is_warned_of_once(tmp_path):
    """Run in a private network namespace (only its own loopback): nothing outside the
    test can reach the server it opens on every interface."""
    folder = tmp_path / "run"
    script = (
        "ip link set lo up && exec "
        f"{sys.executable} -m donutguide.cli guide --simulate --cadence 1 --out {folder} "
        "--host 0.0.0.0 --phd2-port 4400"
    )
    log = tmp_path / "guide.out"
    with open(log, "wb") as out:
        process = subprocess.Popen(
            ["unshare", "-n", "--", "sh", "-c", script],
            stdout=out,
            stderr=subprocess.STDOUT,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
    try:
        deadline = time.monotonic() + 60
        while "watching" not in log.read_text() and time.monotonic() < deadline:
            assert process.poll() is None, log.read_text()
            time.sleep(0.2)
    finally:
        process.send_signal(signal.SIGTERM)  # its own PID: unshare and sh exec into it
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    text = log.read_text()
    assert text.count("no authentication") == 1
    assert "0.0.0.0:4400" in text


def test_a_busy_port_ends_the_command_when_asked_for_and_is_warned_of_otherwise(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        refused = run_cli("guide", "--simulate", "--out", tmp_path / "a", "--phd2-port", port)
        assert refused.returncode == 2
        assert f"cannot serve the PHD2 protocol on 127.0.0.1:{port}" in refused.stderr
        config = tmp_path / "observatory.toml"
        config.write_text(
            f'[mount]\nbackend = "none"\n[camera]\nplate_scale = 1.0\n[run]\nphd2_port = {port}\n',
            encoding="utf-8",
        )
        with SimulatedGuiding(tmp_path / "b", 1.0, "--config", str(config)) as guiding:
            guiding.wait_for(2, timeout=120)
            assert "guiding on without it" in guiding.output()
        assert guiding.process.returncode == 0
