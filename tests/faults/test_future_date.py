"""A frame dated in the future under a real `donutguide guide` (dry run)."""

from __future__ import annotations

import time

from tests.faults.observatory import frames, guided, observatory, write


def _date(seconds: float) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S.000", time.gmtime(seconds))


def test_one_future_date_obs_does_not_turn_guiding_off(tmp_path):
    config = observatory(tmp_path)
    watched = tmp_path / "frames"
    reference, frame = frames()
    now = {"OBJECT": "F", "DATE-OBS": _date(time.time())}
    with guided(config, reference, now) as guiding:
        future = {"OBJECT": "F", "DATE-OBS": _date(time.time() + 86400)}  # a day ahead
        write(watched / "b-future.fits", frame, future)
        guiding.wait_for(2)
        for k in range(3):
            time.sleep(1.1)
            write(watched / f"c-{k}.fits", frame, {"OBJECT": "F", "DATE-OBS": _date(time.time())})
        guiding.wait_for(5)
    rows = guiding.rows("SELECT file, ok, reason FROM frames")
    later = [(file, ok, reason) for file, ok, reason in rows if "/c-" in file]
    assert len(later) == 3
    for file, ok, reason in later:
        assert ok == 1 and "arrived after a frame that started later" not in reason, (file, reason)
    asked = (
        "SELECT COUNT(*) FROM corrections c JOIN frames f ON c.frame = f.id "
        "WHERE f.file LIKE '%/c-%' AND c.requested_ms != 0"
    )
    assert guiding.rows(asked)[0][0] > 0  # corrections still come
