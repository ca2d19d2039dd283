"""A corrupt reference-library file under a real `donutguide guide` (dry run)."""

from __future__ import annotations

from tests.faults.observatory import frames, guided, observatory, write


def test_a_corrupt_library_file_is_set_aside_and_the_field_guided_again(tmp_path):
    config = observatory(tmp_path)
    watched = tmp_path / "frames"
    reference, frame = frames()
    with guided(config, reference):
        pass
    (stored,) = (tmp_path / "run" / "references").glob("*.npy")
    stored.write_bytes(stored.read_bytes()[:300])  # a copy cut short
    with guided(config) as again:
        write(watched / "b-first.fits", reference, {"OBJECT": "F"})
        write(watched / "c-science.fits", frame, {"OBJECT": "F"})
        again.wait_for(3)
    said = again.output()
    assert "the stored reference for field F" in said and "is corrupt" in said
    assert "Traceback" not in said
    events = [m for (m,) in again.rows("SELECT message FROM events")]
    assert any("is corrupt" in m for m in events)
    rows = {
        f.rsplit("/", 1)[-1]: (ok, x, y)
        for f, ok, x, y in again.rows("SELECT file, ok, x, y FROM frames")
    }
    ok, x, y = rows["c-science.fits"]
    assert ok == 1 and abs(x - 1.5) < 0.05 and abs(y + 0.75) < 0.05
    assert list((tmp_path / "run" / "references").glob("*.corrupt-*.npy"))
