"""The simulated camera of `guide --simulate` on a full disk: it says so once, loses the
frames it cannot save, and saves (and the guider guides) again once there is room."""

from __future__ import annotations

import time

from tests.faults.disk import fill, small_disk
from tests.guide.simulated import SimulatedGuiding


def _until(guiding: SimulatedGuiding, condition, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert guiding.process.poll() is None, guiding.output()
        assert time.monotonic() < deadline, guiding.output()
        time.sleep(0.2)


def test_a_full_disk_under_the_camera_is_said_once_and_the_camera_resumes(tmp_path):
    with small_disk(tmp_path / "run" / "frames", "8m") as frames:
        guiding = SimulatedGuiding(tmp_path, 0.5, "--phd2-port", "0", "--monitor-port", "0")
        try:
            guiding.wait_ready()
            guiding.wait_for(3)
            filler = fill(frames)
            _until(guiding, lambda: "cannot save a frame" in guiding.output())
            time.sleep(2.0)
            before = len(guiding.rows("SELECT id FROM frames"))
            filler.unlink()
            _until(guiding, lambda: "saving again" in guiding.output())
            _until(guiding, lambda: len(guiding.rows("SELECT id FROM frames")) >= before + 3)
        finally:
            code = guiding.stop()
    output = guiding.output()
    assert code == 0, output
    assert output.count("simulated camera: cannot save a frame") == 1, output
    assert "No space left on device" in output
    assert "Traceback" not in output
