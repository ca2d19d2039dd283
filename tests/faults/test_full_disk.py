"""A full disk under the run folder of a real `donutguide guide` (dry run): said, retried."""

from __future__ import annotations

import time

from tests.faults.disk import fill, small_disk
from tests.faults.observatory import Guiding, frames, observatory, write


def test_a_full_disk_is_said_and_retried_and_no_frame_is_lost(tmp_path):
    config = observatory(tmp_path)
    watched = tmp_path / "frames"
    reference, frame = frames()
    with small_disk(tmp_path / "run"):
        guiding = Guiding(config)
        try:
            guiding.wait_ready()
            write(watched / "a-reference.fits", reference, {"OBJECT": "F"})
            write(watched / "b-science.fits", frame, {"OBJECT": "F"})
            guiding.wait_for(2)
            filler = fill(tmp_path / "run")
            for k in range(3):
                write(watched / f"c-{k}.fits", frame, {"OBJECT": "F"})
            deadline = time.monotonic() + 60
            while "full" not in guiding.output().lower():
                assert guiding.process.poll() is None, guiding.output()
                assert time.monotonic() < deadline, guiding.output()
                time.sleep(0.2)
            time.sleep(2.0)
            assert guiding.process.poll() is None, guiding.output()  # said, not a crash
            filler.unlink()
            write(watched / "d-science.fits", frame, {"OBJECT": "F"})
            guiding.wait_for(6, timeout=120)
        finally:
            code = guiding.stop()
        assert code == 0, guiding.output()
        names = [file.rsplit("/", 1)[-1] for (file,) in guiding.rows("SELECT file FROM frames")]
    assert sorted(names) == [
        "a-reference.fits",
        "b-science.fits",
        "c-0.fits",
        "c-1.fits",
        "c-2.fits",
        "d-science.fits",
    ]
    assert "Traceback" not in guiding.output()
