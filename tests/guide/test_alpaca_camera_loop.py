"""A short closed loop on alpaca-simulators: its camera and its telescope, one server.

The simulator's camera renders the telescope's pointing from a local star catalogue
(see `tests.sources.test_alpaca_camera`), and its pulses move the telescope at
once: the calibration is measured through them, then a jump of the stars (a pulse
the guider did not send) is guided out. (Seen here: the PID's integral, filled by the
14 px jump, then holds the stars about 0.8 px past the lock for several frames.)
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from donutguide.guide.calibration import Calibration
from donutguide.guide.live_calibration import calibrate_from_folder
from donutguide.guide.loop import Guider
from donutguide.guide.references import ReferenceLibrary
from donutguide.guide.store import Store
from donutguide.guide.watch import guide_folder
from donutguide.mounts.alpaca import AlpacaMount
from donutguide.mounts.base import Direction
from donutguide.settings import GuideSettings
from donutguide.sources.alpaca_camera import AlpacaCamera
from donutguide.sources.camera_loop import CameraSource
from tests.alpaca_server import running_alpaca
from tests.sources.test_alpaca_camera import DEC, _config, _point

pytestmark = pytest.mark.alpaca

SENSOR = 512  # px a side: cabaret renders a smaller sensor faster
PLATE_SCALE = 2 * 206.265 * 10.0 / 8000.0  # arcsec per binned px: 10 um pixels at 8 m, bin 2


def _small(folder):
    import yaml

    path = _config(folder)
    config = yaml.safe_load(path.read_text(encoding="utf-8"))
    camera = config["devices"]["camera"][0]
    camera.update(cameraxsize=SENSOR, cameraysize=SENSOR, numx=SENSOR, numy=SENSOR)
    path.write_text(yaml.safe_dump(config), encoding="utf-8")
    return path


def _guide(mount, calibration, source, folder, stop, shifts) -> None:
    store = Store(folder / "guide.sqlite")
    try:
        settings = GuideSettings(cadence=1.0, max_shift=40.0)
        guider = Guider(mount, calibration, store, ReferenceLibrary(folder / "refs"), settings)
        guider.events.subscribe(
            lambda event: (
                shifts.append((event.shift.x, event.shift.y))
                if type(event).__name__ == "FrameMeasured" and event.shift.ok
                else None
            )
        )
        guide_folder(guider, source, settle=0.2, stop=stop)
    finally:
        store.close()


def test_calibrates_and_guides_through_the_alpaca_camera_and_mount(tmp_path):
    with running_alpaca(_small(tmp_path)) as server:
        _point(server.address)
        mount = AlpacaMount(server.address, 0).connect()
        camera = AlpacaCamera(server.address, 0)
        rates = mount.guide_rates()

        def source(name: str) -> CameraSource:
            return CameraSource(camera, exposure=0.2, binning=2, folder=tmp_path / name)

        calibration = calibrate_from_folder(
            mount,
            source("calibration"),
            duration_ms=1500.0,
            steps=2,
            backlash_steps=0,
            settle=0.2,
            frame_timeout=60.0,
            guide_rates=rates,
        )
        expected = Calibration.from_optics(
            plate_scale=PLATE_SCALE, angle=0.0, guide_rates=rates, declination=DEC
        )
        for axis in (0, 1):
            speed, optics = (np.linalg.norm(c.matrix[:, axis]) for c in (calibration, expected))
            assert speed == pytest.approx(optics, rel=0.15), calibration.matrix

        shifts: list = []
        stop = threading.Event()
        guiding = source("guided")
        thread = threading.Thread(
            target=_guide,
            args=(mount, calibration, guiding, tmp_path, stop, shifts),
            daemon=True,
        )
        thread.start()
        try:
            deadline = time.monotonic() + 60.0
            while len(shifts) < 2 and time.monotonic() < deadline:
                time.sleep(0.1)
            mount.pulse_guide(Direction.NORTH, 2000.0)  # a jump the guider did not send
            count = len(shifts)
            while len(shifts) < count + 8 and time.monotonic() < deadline + 60.0:
                time.sleep(0.1)
        finally:
            stop.set()
            thread.join(timeout=30)
            mount.close()
            camera.close()
    jumped = max(np.hypot(x, y) for x, y in shifts[count : count + 3])
    assert jumped > 5.0, shifts  # the camera saw the jump: 7.2" = 14 px
    after = [float(np.hypot(x, y)) for x, y in shifts[count:]]
    assert min(after) < 0.1, after  # the guider brought the stars back
    assert after[-1] < 1.0, after  # and kept them near
