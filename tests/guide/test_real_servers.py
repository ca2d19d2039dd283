"""`donutguide guide` closing the loop through real mount servers.

A camera in the test renders frames from the pointing the server reports (plus
an injected offset and drift) into a folder; `donutguide guide`, run as a user
would in its own process, watches that folder and pulses the mount through the
server. The stars must come back after a 5 px jump. The INDI simulator
re-publishes RA in steps of 1.5" x cos(dec): at Dec 60 and 10"/px a step is
0.075 px, well under the 0.3 px asked for.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from alpaca.telescope import Telescope

from donutguide.mounts.alpaca import AlpacaMount
from donutguide.mounts.indi import IndiMount
from tests.alpaca_server import running_alpaca
from tests.indi_server import point_west_of_meridian, running_indi
from tests.pointing_camera import PointingCamera

RA, DEC = 150.0, 60.0
CADENCE = 1.5  # s between frames
TOLERANCE = 0.3  # px
DRIFT = (0.0, 0.02)  # arcsec/s (West, North), injected


def _config(folder: Path, backend: str, address: str, device, plate_scale: float) -> Path:
    device_line = f'device = "{device}"' if isinstance(device, str) else f"device = {device}"
    path = folder / "observatory.toml"
    path.write_text(
        f"""
[mount]
backend = "{backend}"
address = "{address}"
{device_line}
timeout = 5.0
settle = 1.0

[camera]
plate_scale = {plate_scale}

[control]
max_pulse_ms = 10000.0

[measure]
max_shift = 30.0

[run]
folder = "run"
watch = "frames"
""",
        encoding="utf-8",
    )
    (folder / "frames").mkdir()
    return path


class Guiding:
    """`donutguide guide` in its own process, stopped with SIGTERM like a service."""

    def __init__(self, config: Path):
        self.config = config
        self.log = config.parent / "guide.out"
        with open(self.log, "wb") as out:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "donutguide.cli", "guide", "--config", str(config)],
                stdout=out,
                stderr=subprocess.STDOUT,
                env={**os.environ, "PYTHONUNBUFFERED": "1"},
            )
        self.database = config.parent / "run" / "guide.sqlite"

    def rows(self, query: str) -> list:
        if not self.database.exists():
            return []
        with sqlite3.connect(self.database, timeout=10) as connection:
            try:
                return connection.execute(query).fetchall()
            except sqlite3.OperationalError as error:
                if "no such table" in str(error):  # the log file exists, its tables not yet
                    return []
                raise

    def wait_for(self, count: int, timeout: float = 60.0) -> None:
        """Wait until ``count`` frames are in the log."""
        deadline = time.monotonic() + timeout
        while len(self.rows("SELECT id FROM frames")) < count:
            assert self.process.poll() is None, self.output()
            assert time.monotonic() < deadline, self.output()
            time.sleep(0.2)

    def wait_ready(self, timeout: float = 60.0) -> None:
        """Wait until it says it is watching the folder."""
        deadline = time.monotonic() + timeout
        while "watching" not in self.output():
            assert self.process.poll() is None, self.output()
            assert time.monotonic() < deadline, self.output()
            time.sleep(0.1)

    def output(self) -> str:
        return self.log.read_text(errors="replace")

    def stop(self) -> int:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        return self.process.returncode


def _run(camera: PointingCamera, guiding: Guiding, seconds: float) -> list[np.ndarray]:
    """Expose every CADENCE s for ``seconds``; return the true star offsets."""
    truths = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        started = time.monotonic()
        _, truth = camera.expose()
        truths.append(truth)
        assert guiding.process.poll() is None, guiding.output()
        time.sleep(max(0.0, CADENCE - (time.monotonic() - started)))
    return truths


def _recovers(truths: list[np.ndarray]) -> None:
    residual = [float(np.hypot(*t)) for t in truths]
    assert max(residual[:2]) > 3.0  # the jump was seen by the camera
    assert max(residual[-4:]) <= TOLERANCE, residual


@contextlib.contextmanager
def indi_observatory(folder: Path, **camera_options):
    """indiserver with the mount pointed at (RA, DEC), a config and a camera on it."""
    with running_indi() as server:
        mount = IndiMount(server.address).connect()
        point_west_of_meridian(mount, RA, DEC)
        config = _config(folder, "indi", server.address, "Telescope Simulator", 10.0)
        camera = PointingCamera(mount, folder / "frames", plate_scale=10.0, **camera_options)
        try:
            yield server, config, camera
        finally:
            camera.mount.close()


def _closed_loop(config: Path, camera: PointingCamera) -> None:
    guiding = Guiding(config)
    try:
        camera.expose()  # the reference
        guiding.wait_for(1)
        camera.shift_by(3.0, 4.0)
        truths = _run(camera, guiding, 36.0)
        _recovers(truths)
        applied = guiding.rows("SELECT axis, applied_ms FROM corrections WHERE applied_ms > 0")
        assert {axis for axis, _ in applied} == {"ra", "dec"}
        held = guiding.rows("SELECT reason FROM frames WHERE reason LIKE 'not used:%'")
        assert held  # frames exposed while the mount moved were not used
    finally:
        assert guiding.stop() == 0, guiding.output()
    assert "stopped:" in guiding.output()


@pytest.mark.indi
def test_guiding_through_indiserver_brings_the_stars_back(tmp_path):
    with indi_observatory(tmp_path, drift=DRIFT) as (_, config, camera):
        _closed_loop(config, camera)


@pytest.mark.alpaca
def test_guiding_through_alpaca_brings_the_stars_back(tmp_path):
    with running_alpaca() as server:
        direct = Telescope(server.address, 0)
        direct.Connected = True
        direct.Unpark()
        direct.Tracking = True
        direct.SyncToCoordinates(RA / 15.0, DEC)
        mount = AlpacaMount(server.address, 0).connect()
        config = _config(tmp_path, "alpaca", server.address, 0, 2.0)
        camera = PointingCamera(mount, tmp_path / "frames", plate_scale=2.0, drift=DRIFT)
        try:
            _closed_loop(config, camera)
        finally:
            mount.close()


@pytest.mark.indi
def test_guiding_survives_indiserver_killed_and_restarted(tmp_path):
    with indi_observatory(tmp_path) as (server, config, camera):
        guiding = Guiding(config)
        try:
            camera.expose()
            guiding.wait_for(1)
            camera.shift_by(2.0, 2.0)
            _run(camera, guiding, 15.0)
            server.stop()  # the server dies mid-night; the camera goes on
            camera.shift_by(2.0, -2.0)
            _run(camera, guiding, 6.0)
            server.start()
            camera.mount.close()
            camera.mount = IndiMount(server.address).connect()  # the observatory points again
            point_west_of_meridian(camera.mount, RA, DEC)
            truths = _run(camera, guiding, 36.0)
            assert max(float(np.hypot(*t)) for t in truths[-4:]) <= TOLERANCE
            events = [m for (m,) in guiding.rows("SELECT message FROM events")]
            assert any("mount lost" in m for m in events), events
            assert any("mount reconnected after" in m for m in events), events
            unsent = guiding.rows("SELECT note FROM corrections WHERE note LIKE 'not sent:%'")
            assert unsent  # the gap is in the log: corrections decided, not sent
        finally:
            assert guiding.stop() == 0, guiding.output()
