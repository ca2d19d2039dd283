"""One guider per run folder, and a guider killed with SIGKILL then started again."""

from __future__ import annotations

import signal

from tests.faults.observatory import Guiding, frames, observatory, write


def _science(folder, name, image):
    write(folder / name, image, {"OBJECT": "F"})


def test_a_second_guider_on_the_folder_refuses_naming_the_first(tmp_path):
    config = observatory(tmp_path)
    watched = tmp_path / "frames"
    reference, frame = frames()
    first = Guiding(config)
    second = None
    try:
        first.wait_ready()
        second = Guiding(config)
        assert second.process.wait(timeout=60) == 2, second.output()
        said = second.output()
        assert f"is in use by another guider (PID {first.process.pid}" in said
        assert "Traceback" not in said
        _science(watched, "a-reference.fits", reference)
        _science(watched, "b-science.fits", frame)
        first.wait_for(2)
    finally:
        if second is not None:
            second.stop()
        assert first.stop() == 0, first.output()
    files = [file for (file,) in first.rows("SELECT file FROM frames")]
    assert len(files) == len(set(files)) == 2  # logged once: one guider guided
    pulses = first.rows("SELECT COUNT(*) FROM corrections")[0][0]
    assert pulses <= 2  # one frame's x and y at most, from one guider


def test_a_guider_killed_with_sigkill_is_followed_without_a_row_lost_or_doubled(tmp_path):
    config = observatory(tmp_path)
    watched = tmp_path / "frames"
    reference, frame = frames()
    killed = Guiding(config)
    try:
        killed.wait_ready()
        _science(watched, "a-reference.fits", reference)
        for k in range(3):
            _science(watched, f"b-{k}.fits", frame)
        killed.wait_for(4)
    finally:
        killed.process.send_signal(signal.SIGKILL)
        killed.process.wait(timeout=30)
    _science(watched, "c-while-down.fits", frame)  # exposed while no guider ran
    again = Guiding(config)  # the dead guider's lock is taken over
    try:
        again.wait_ready()
        _science(watched, "d-after.fits", frame)
        again.wait_for(6)
    finally:
        assert again.stop() == 0, again.output()
    rows = again.rows("SELECT id, file, reason FROM frames")
    names = [file.rsplit("/", 1)[-1] for _, file, _ in rows]
    assert sorted(names) == sorted(
        [
            "a-reference.fits",
            "b-0.fits",
            "b-1.fits",
            "b-2.fits",
            "c-while-down.fits",
            "d-after.fits",
        ]
    )
    stale = next(row for row in rows if row[1].endswith("c-while-down.fits"))
    asked = f"SELECT COUNT(*) FROM corrections WHERE frame = {stale[0]} AND requested_ms != 0"
    sent = again.rows(asked)[0][0]
    assert sent == 0 and "not used" in stale[2]  # a stale frame is never pulsed
