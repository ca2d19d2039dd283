"""A new field with no OBJECT in its headers, after a night on another (dry run)."""

from __future__ import annotations

from tests.faults.observatory import Guiding, frames, observatory, write


def test_a_new_field_without_object_is_acquired_not_refused_all_night(tmp_path):
    config = observatory(tmp_path)
    watched = tmp_path / "frames"
    night_one, _ = frames(seed=1)
    first = Guiding(config)
    try:
        first.wait_ready()
        write(watched / "a-night-one.fits", night_one, {})  # no OBJECT: the key has no name
        first.wait_for(1)
    finally:
        assert first.stop() == 0, first.output()
    reference, frame = frames(shift=(1.5, -0.75), seed=2)  # another field, same camera
    again = Guiding(config)
    try:
        again.wait_ready()
        write(watched / "b-new-field.fits", reference, {})
        for k in range(4):
            write(watched / f"c-{k}.fits", frame, {})
        again.wait_for(6, timeout=120)
    finally:
        assert again.stop() == 0, again.output()
    rows = {
        file.rsplit("/", 1)[-1]: (ok, x, y, reason)
        for file, ok, x, y, reason in again.rows("SELECT file, ok, x, y, reason FROM frames")
    }
    trusted = [rows[f"c-{k}.fits"] for k in range(4) if rows[f"c-{k}.fits"][0] == 1]
    assert len(trusted) >= 3, rows  # the new field is guided on
    for _, x, y, _ in trusted:
        assert abs(x - 1.5) < 0.05 and abs(y + 0.75) < 0.05  # against its own reference
