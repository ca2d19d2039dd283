"""`IndiCamera` on the real INDI CCD simulator: readout, gain and fresh images only."""

from __future__ import annotations

import time

import numpy as np
import pytest

from donutguide import measure_shift
from donutguide.mounts.base import Direction
from donutguide.sources.camera import Readout, Subframe
from tests.indi_sky import CCD, indi_sky

pytestmark = pytest.mark.indi


def _expose(camera, duration: float, readout: Readout) -> np.ndarray:
    camera.start(duration, readout)
    return camera.wait(duration + 20.0).data.astype(float)


def _starlight(data: np.ndarray) -> float:
    return float(np.sum(data - np.median(data)))


def test_binning_subframe_gain_and_no_stale_image():
    with indi_sky() as sky:
        camera = sky.camera
        assert camera.sensor() == (1280, 1024)
        assert _expose(camera, 0.5, Readout(1)).shape == (1024, 1280)
        binned = _expose(camera, 0.5, Readout(2, gain=90))
        assert binned.shape == (512, 640)

        # a sub-frame holds the same sky as the full frame's pixels there
        box = Subframe(x=200, y=100, width=400, height=300)
        sub = _expose(camera, 0.5, Readout(2, box, gain=90))
        assert sub.shape == (150, 200)
        same = measure_shift(binned[50:200, 100:300], sub)
        assert same.ok and abs(same.x) < 0.1 and abs(same.y) < 0.1, same

        # the gain reaches the driver, and more gain gives more signal
        low = _starlight(_expose(camera, 0.5, Readout(2, gain=50)))
        assert camera.client.vector(CCD, "CCD_GAIN").values["GAIN"] == 50.0
        high = _starlight(_expose(camera, 0.5, Readout(2, gain=90)))
        assert camera.client.vector(CCD, "CCD_GAIN").values["GAIN"] == 90.0
        assert high > 1.1 * low

        # after the telescope moves, the next image shows it: the last one is not reused
        sky.mount.pulse_guide(Direction.NORTH, 2000.0)
        assert sky.mount.wait_pulses(10.0)
        time.sleep(1.5)  # the telescope simulator publishes its pointing at its poll
        moved = measure_shift(binned, _expose(camera, 0.5, Readout(2, gain=90)))
        assert moved.ok and np.hypot(moved.x, moved.y) > 5.0, moved  # 15" = 6.3 px binned
