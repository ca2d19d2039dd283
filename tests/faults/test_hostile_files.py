"""Malformed and hostile files in the watched folder of a real `donutguide guide` (dry run).

Every file gets a frame row with its reason; good frames written after a bad one are
guided on; the guider's memory stays small whatever a file declares.
"""

from __future__ import annotations

import time

from tests.faults.observatory import (
    Guiding,
    frames,
    guided,
    gzip_bomb,
    observatory,
    peak_memory,
    write,
)

_LIMIT = int(1.5 * 2**30)


def _card(text: str) -> bytes:
    return text.ljust(80).encode("ascii")


def _malformed(path, good_bytes: bytes, old: bytes, new: bytes) -> None:
    content = bytearray(good_bytes)
    start = content.find(old)
    content[start : start + len(new)] = new
    path.write_bytes(bytes(content))


def _rows(guiding: Guiding) -> dict[str, tuple]:
    rows = guiding.rows("SELECT file, ok, x, y, reason FROM frames")
    return {file.rsplit("/", 1)[-1]: (ok, x, y, reason) for file, ok, x, y, reason in rows}


def test_malformed_headers_are_logged_and_the_good_frames_after_them_guided(tmp_path):
    config = observatory(tmp_path)
    watched = tmp_path / "frames"
    reference, frame = frames()
    write(tmp_path / "good.fits", frame, {"OBJECT": "F"})
    good = (tmp_path / "good.fits").read_bytes()
    with guided(config, reference) as guiding:
        _malformed(watched / "b-naxis2.fits", good, b"NAXIS2  ", b" " * 80)
        end = good.find(b"END     ")
        _malformed(
            watched / "c-exptime.fits",
            good,
            good[end : end + 80],
            _card("EXPTIME =                1.2.3") + _card("END"),
        )
        binning = good[end : end + 80]
        _malformed(
            watched / "c2-xbinning.fits",
            good,
            binning,
            _card("XBINNING=                1e999") + _card("END"),
        )
        write(watched / "d-science.fits", frame, {"OBJECT": "F"})
        guiding.wait_for(5, timeout=120)
        assert guiding.process.poll() is None, guiding.output()  # still guiding
    rows = _rows(guiding)
    assert rows["b-naxis2.fits"][0] == 0 and "has no NAXIS2 card" in rows["b-naxis2.fits"][3]
    assert rows["c-exptime.fits"][0] == 0 and "EXPTIME =" in rows["c-exptime.fits"][3]
    assert "c2-xbinning.fits" in rows  # an infinite binning: a row like any frame
    ok, x, y, _ = rows["d-science.fits"]
    assert ok == 1 and abs(x - 1.5) < 0.05 and abs(y + 0.75) < 0.05
    assert "Traceback" not in guiding.output()
    assert "2 frame(s) measured, 0 of them not trusted, 2 file(s) unreadable" in guiding.output()
    # started again: the malformed files are in the log, so they are not read again
    with guided(config) as again:
        write(watched / "e-science.fits", frame, {"OBJECT": "F"})
        again.wait_for(6)
    names = [file for (file,) in again.rows("SELECT file FROM frames")]
    assert len(names) == len(set(names)) == 6


def test_a_gzip_bomb_is_logged_with_the_guider_s_memory_small(tmp_path):
    config = observatory(tmp_path)
    watched = tmp_path / "frames"
    reference, frame = frames()
    with guided(config, reference) as guiding:
        size = gzip_bomb(watched / "b-declared.fits.gz", (40000, 40000), 3 << 30)
        assert size < 4 << 20  # a few megabytes declaring 3 GB
        gzip_bomb(watched / "c-extension.fits.gz", None, 3 << 30)
        write(watched / "d-science.fits", frame, {"OBJECT": "F"})
        deadline = time.monotonic() + 120
        peak = 0
        while len(guiding.rows("SELECT id FROM frames")) < 4 and time.monotonic() < deadline:
            assert guiding.process.poll() is None, guiding.output()
            peak = max(peak, peak_memory(guiding.process.pid))
            time.sleep(0.2)
        peak = max(peak, peak_memory(guiding.process.pid))
    rows = _rows(guiding)
    assert peak < _LIMIT, f"peak memory {peak / 2**20:.0f} MiB"
    assert "declares an image of 3052 MiB" in rows["b-declared.fits.gz"][3]
    assert "inflates to more than 1024 MiB" in rows["c-extension.fits.gz"][3]
    assert rows["d-science.fits"][0] == 1
