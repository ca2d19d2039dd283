"""FolderSource: real FITS files written into a temporary folder while it watches."""

from __future__ import annotations

import io
import os
import queue
import threading
from contextlib import contextmanager

import numpy as np
import pytest
from astropy.io import fits

from donutguide import InputError
from donutguide.io.fits import read_frame
from donutguide.sources import folder
from donutguide.sources.folder import FolderSource, is_fits_name
from donutguide.sources.headers import declination, exposure_time, start_time
from donutguide.sources.pixels import ZERO_TAIL_WAIT

SETTLE = 0.2
WAIT = 15.0  # the longest any test waits for one arrival
_END = object()


def image(seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(100, 4000, (64, 64)).astype(np.int16)


def fits_bytes(data=None, **header) -> bytes:
    hdu = fits.PrimaryHDU(image() if data is None else data)
    header.setdefault("IMAGETYP", "Light Frame")
    header.setdefault("EXPTIME", 10.0)
    for key, value in header.items():
        if value is not None:
            hdu.header[key.replace("_", "-")] = value
    buffer = io.BytesIO()
    hdu.writeto(buffer)
    return buffer.getvalue()


def write(path, content: bytes) -> None:
    with open(path, "wb") as handle:
        handle.write(content)


class Watcher:
    """Runs `FolderSource.arrivals` in a thread that feeds a queue."""

    def __init__(self, source: FolderSource, **options) -> None:
        self.stop = threading.Event()
        self.queue: queue.Queue = queue.Queue()
        iterator = source.arrivals(self.stop, **options)  # existing=False counts from here
        self.thread = threading.Thread(target=self._run, args=(iterator,), daemon=True)

    def _run(self, iterator) -> None:
        try:
            for arrival in iterator:
                self.queue.put(arrival)
        except BaseException as error:  # handed to the test, which fails on it
            self.queue.put(error)
        finally:
            self.queue.put(_END)

    def next(self, timeout: float = WAIT):
        try:
            item = self.queue.get(timeout=timeout)
        except queue.Empty:
            pytest.fail(f"nothing arrived within {timeout} s")
        if isinstance(item, BaseException):
            raise item
        return item

    def nothing(self, within: float = 4 * SETTLE) -> None:
        try:
            item = self.queue.get(timeout=within)
        except queue.Empty:
            return
        pytest.fail(f"expected nothing, got {item!r}")


@contextmanager
def watching(source: FolderSource, **options):
    watcher = Watcher(source, **options)
    watcher.thread.start()
    try:
        yield watcher
    finally:
        watcher.stop.set()
        watcher.thread.join(timeout=WAIT)


def test_new_file_yields_frame_time_and_exposure(tmp_path):
    data = image(1)
    with watching(FolderSource(tmp_path, settle=SETTLE)) as watcher:
        write(tmp_path / "m31_001.fits", fits_bytes(data, DATE_OBS="2024-05-01T21:03:04.250"))
        arrival = watcher.next()
    assert arrival.status == "frame"
    assert arrival.path == tmp_path / "m31_001.fits"
    assert np.array_equal(arrival.frame.data, data)
    assert arrival.t_start == pytest.approx(1714597384.25)
    assert arrival.exposure == 10.0
    assert not arrival.late
    assert arrival.reason == ""


def test_date_only_with_time_obs_and_exposure_fallback(tmp_path):
    content = fits_bytes(DATE_OBS="2024-05-01", TIME_OBS="21:03:04", EXPTIME=None, EXPOSURE=30.0)
    with watching(FolderSource(tmp_path, settle=SETTLE)) as watcher:
        write(tmp_path / "old_maxim.fit", content)
        arrival = watcher.next()
    assert arrival.status == "frame"
    assert arrival.t_start == pytest.approx(1714597384.0)
    assert arrival.exposure == 30.0


@pytest.mark.parametrize(
    ("header", "expected"),
    [
        ({"DATE-OBS": "2024-01-01T00:00:01.5"}, 1704067201.5),
        ({"DATE-OBS": "2024-01-01T00:00:01Z"}, 1704067201.0),
        ({"DATE-OBS": "2024-01-01", "UT": "00:00:02"}, 1704067202.0),
        ({"DATE-OBS": "2024-01-01"}, None),
        ({"DATE-OBS": "2024-02-30T00:00:00"}, None),
        ({"DATE-OBS": "yesterday"}, None),
        ({}, None),
    ],
)
def test_start_time(header, expected):
    assert start_time(header) == (None if expected is None else pytest.approx(expected))


def test_exposure_falls_back_to_exposure_keyword():
    assert exposure_time({"EXPOSURE": 5}) == 5.0
    assert exposure_time({"EXPTIME": "n/a"}) is None


@pytest.mark.parametrize(
    ("header", "expected"),
    [
        ({"OBJCTDEC": "+45 12 30"}, 45.208333),
        ({"OBJCTDEC": "-05:30:00"}, -5.5),
        ({"OBJCTDEC": "-00 30 00"}, -0.5),
        ({"OBJCTDEC": "12d30m00s"}, 12.5),
        ({"OBJCTDEC": "12d30m"}, 12.5),
        ({"OBJCTDEC": "45D12M30S"}, 45.208333),
        ({"OBJCTDEC": "+45*12:30"}, 45.208333),  # LX200 style
        ({"OBJCTDEC": "+045 12 30"}, 45.208333),
        ({"OBJCTDEC": "+45 12.5"}, 45.208333),
        ({"OBJCTDEC": "45°12'30\""}, 45.208333),
        ({"OBJCTDEC": "n/a", "DEC": 33.25}, 33.25),
        ({"DEC": "-20.5"}, -20.5),
        ({"OBJCTDEC": "+91 00 00"}, None),
        ({"OBJCTDEC": "45 61 00"}, None),
        ({"DEC": True}, None),
        ({}, None),
    ],
)
def test_declination(header, expected):
    assert declination(header) == (None if expected is None else pytest.approx(expected))


def test_non_fits_names_are_ignored(tmp_path):
    assert is_fits_name("A.FTS.GZ") and is_fits_name("b.fits.fz") and is_fits_name("c.fit")
    with watching(FolderSource(tmp_path, settle=SETTLE)) as watcher:
        for name in ("notes.txt", ".hidden.fits", "frame.fits.part", "frame.tmp", "x.tmp.fits"):
            write(tmp_path / name, fits_bytes())
        write(tmp_path / "good.fts", fits_bytes())
        assert watcher.next().path.name == "good.fts"
        watcher.nothing()


def test_calibration_frames_are_skipped_with_a_reason(tmp_path):
    kinds = {"bias": "Bias Frame", "dark": "Dark Frame", "flat": "FLAT", "light": "LIGHT"}
    with watching(FolderSource(tmp_path, settle=SETTLE)) as watcher:
        for second, (name, kind) in enumerate(kinds.items()):
            date = f"2024-05-01T21:00:0{second}"
            write(tmp_path / f"{name}.fits", fits_bytes(IMAGETYP=kind, DATE_OBS=date))
        arrivals = {arrival.path.stem: arrival for arrival in (watcher.next() for _ in kinds)}
    for name in ("bias", "dark", "flat"):
        assert arrivals[name].status == "skipped"
        assert arrivals[name].frame is None
        assert kinds[name] in arrivals[name].reason
    assert arrivals["light"].status == "frame"


def test_half_written_file_waits_until_complete(tmp_path):
    data = image(2)
    content = fits_bytes(data, DATE_OBS="2024-05-01T21:00:00")
    half = 2880 + data.nbytes // 2
    path = tmp_path / "growing.fits"
    with watching(FolderSource(tmp_path, settle=SETTLE, give_up=60.0)) as watcher:
        write(path, content[:half])
        watcher.nothing(within=5 * SETTLE)
        with open(path, "ab") as handle:
            handle.write(content[half:])
        arrival = watcher.next()
        watcher.nothing()
    assert arrival.status == "frame"
    assert np.array_equal(arrival.frame.data, data)


def fill_in(path, content: bytes, data_at: int, chunks: int, pause: float) -> None:
    """Write ``content`` as a pre-allocating camera program does: zeros first, then pixels."""
    write(path, content[:data_at] + bytes(len(content) - data_at))
    step = -(-(len(content) - data_at) // chunks)
    for start in range(data_at, len(content), step):
        threading.Event().wait(pause)
        with open(path, "r+b") as handle:
            handle.seek(start)
            handle.write(content[start : start + step])
            handle.flush()
            os.fsync(handle.fileno())


def test_pre_allocated_file_filled_in_slowly_is_one_frame_of_the_finished_pixels(tmp_path):
    data = image(7)
    content = fits_bytes(data, DATE_OBS="2024-05-01T21:00:00")
    path = tmp_path / "preallocated.fits"
    with watching(FolderSource(tmp_path, settle=SETTLE)) as watcher:
        fill_in(path, content, data_at=2880, chunks=6, pause=3 * SETTLE)
        arrival = watcher.next()
        watcher.nothing(within=ZERO_TAIL_WAIT + 4 * SETTLE)
    assert (arrival.status, arrival.reason) == ("frame", "")
    assert np.array_equal(arrival.frame.data, data)


def test_a_frame_ending_in_a_dead_row_is_waited_for_not_refused(tmp_path):
    data = image(8)
    data[-1] = 0
    data[:, 5] = 0  # a dead column too
    # give_up bounds the wait for a zero last row (the full wait: the pre-allocated file)
    with watching(FolderSource(tmp_path, settle=SETTLE, give_up=1.0)) as watcher:
        write(tmp_path / "dead_row.fits", fits_bytes(data))
        arrival = watcher.next()
        watcher.nothing()
    assert arrival.status == "frame"
    assert np.array_equal(arrival.frame.data, data)


def test_corrupt_file_is_an_error_and_the_next_file_still_comes(tmp_path):
    garbage = np.random.default_rng(3).integers(0, 256, 20000, dtype=np.uint8).tobytes()
    with watching(FolderSource(tmp_path, settle=SETTLE, give_up=1.0)) as watcher:
        write(tmp_path / "corrupt.fits", garbage)
        arrival = watcher.next()
        assert arrival.status == "error"
        assert arrival.frame is None
        assert "corrupt.fits" in arrival.reason
        write(tmp_path / "next.fits", fits_bytes())
        arrival = watcher.next()
    assert (arrival.path.name, arrival.status) == ("next.fits", "frame")


def test_blank_image_is_an_error(tmp_path):
    with watching(FolderSource(tmp_path, settle=SETTLE, give_up=1.0)) as watcher:
        write(tmp_path / "blank.fits", fits_bytes(np.zeros((64, 64), np.int16)))
        arrival = watcher.next()
    assert arrival.status == "error"
    assert "blank" in arrival.reason


def test_burst_comes_out_in_time_order(tmp_path):
    contents = [fits_bytes(DATE_OBS=f"2024-05-01T21:00:{second:02d}") for second in (30, 20, 10)]
    with watching(FolderSource(tmp_path, settle=SETTLE)) as watcher:
        for name, content in zip("abc", contents, strict=True):
            write(tmp_path / f"{name}.fits", content)
        arrivals = [watcher.next() for _ in contents]
    assert [arrival.path.name for arrival in arrivals] == ["c.fits", "b.fits", "a.fits"]
    assert not any(arrival.late for arrival in arrivals)


def test_late_file_is_flagged(tmp_path):
    with watching(FolderSource(tmp_path, settle=SETTLE)) as watcher:
        write(tmp_path / "first.fits", fits_bytes(DATE_OBS="2024-05-01T21:00:30"))
        assert not watcher.next().late
        write(tmp_path / "late.fits", fits_bytes(DATE_OBS="2024-05-01T21:00:00"))
        late = watcher.next()
        write(tmp_path / "after.fits", fits_bytes(DATE_OBS="2024-05-01T21:01:00"))
        after = watcher.next()
    assert (late.path.name, late.late) == ("late.fits", True)
    assert (after.path.name, after.late) == ("after.fits", False)


def test_existing_files_first_oldest_first_and_done_ones_skipped(tmp_path):
    write(tmp_path / "e1.fits", fits_bytes(DATE_OBS="2024-05-01T20:00:00"))
    write(tmp_path / "e2.fits", fits_bytes(DATE_OBS="2024-05-01T20:20:00"))
    write(tmp_path / "e3.fits", fits_bytes(DATE_OBS="2024-05-01T20:10:00"))
    asked = []

    def done(path: str) -> bool:
        asked.append(path)
        return path.endswith("e1.fits")

    source = FolderSource(tmp_path, settle=SETTLE, done=done)
    with watching(source) as watcher:
        assert [watcher.next().path.name for _ in range(2)] == ["e3.fits", "e2.fits"]
        write(tmp_path / "new.fits", fits_bytes(DATE_OBS="2024-05-01T20:30:00"))
        assert watcher.next().path.name == "new.fits"
        watcher.nothing()
    assert str(tmp_path / "e1.fits") in asked
    with watching(source) as watcher:  # a second pass yields nothing already yielded
        watcher.nothing()


def test_existing_false_yields_only_new_files(tmp_path):
    write(tmp_path / "old.fits", fits_bytes())
    with watching(FolderSource(tmp_path, settle=SETTLE), existing=False) as watcher:
        write(tmp_path / "new.fits", fits_bytes())
        assert watcher.next().path.name == "new.fits"
        watcher.nothing()


def test_a_file_written_again_under_its_name_is_read_again(tmp_path):
    # some camera programs keep overwriting one file (latest.fits): each version counts
    write(tmp_path / "old.fits", fits_bytes())
    with watching(FolderSource(tmp_path, settle=SETTLE), existing=False) as watcher:
        for seed, date in ((1, "2024-05-01T20:00:00"), (2, "2024-05-01T20:01:00")):
            write(tmp_path / "latest.fits", fits_bytes(image(seed), DATE_OBS=date))
            arrival = watcher.next()
            assert arrival.path.name == "latest.fits" and not arrival.late
            assert np.array_equal(arrival.frame.data, image(seed))
        watcher.nothing()  # read once per version, not once per rescan
        write(tmp_path / "old.fits", fits_bytes(image(3), DATE_OBS="2024-05-01T20:02:00"))
        assert np.array_equal(watcher.next().frame.data, image(3))  # present at start


def test_the_same_exposure_rewritten_with_a_new_header_is_not_a_new_frame(tmp_path):
    # a plate solver adds its WCS to the file the camera wrote: one exposure, not two
    date = "2024-05-01T20:00:00"
    with watching(FolderSource(tmp_path, settle=SETTLE)) as watcher:
        write(tmp_path / "m1.fits", fits_bytes(image(5), DATE_OBS=date))
        assert watcher.next().status == "frame"
        write(tmp_path / "m1.fits", fits_bytes(image(5), DATE_OBS=date, PLTSOLVD=True))
        again = watcher.next()
        assert again.status == "skipped" and again.frame is None
        assert "same exposure written again" in again.reason
        write(tmp_path / "m1.fits", fits_bytes(image(6), DATE_OBS=date))  # new pixels
        assert watcher.next().status == "frame"


def test_atomic_rename_is_picked_up(tmp_path):
    data = image(4)
    with watching(FolderSource(tmp_path, settle=SETTLE)) as watcher:
        write(tmp_path / "frame.fits.tmp", fits_bytes(data))
        os.replace(tmp_path / "frame.fits.tmp", tmp_path / "frame.fits")
        arrival = watcher.next()
        watcher.nothing()
    assert arrival.path.name == "frame.fits"
    assert np.array_equal(arrival.frame.data, data)


def test_recursive_watches_sub_folders(tmp_path):
    night = tmp_path / "2024-05-01"
    night.mkdir()
    with watching(FolderSource(tmp_path, settle=SETTLE, recursive=True)) as watcher:
        write(night / "deep.fits", fits_bytes())
        assert watcher.next().path == night / "deep.fits"


def test_stop_ends_the_iterator(tmp_path):
    watcher = Watcher(FolderSource(tmp_path, settle=SETTLE))
    watcher.thread.start()
    try:
        watcher.nothing(within=2 * SETTLE)
        watcher.stop.set()
        assert watcher.queue.get(timeout=WAIT) is _END
    finally:
        watcher.stop.set()
        watcher.thread.join(timeout=WAIT)
    assert not watcher.thread.is_alive()


def test_missing_folder_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="no-such-night"):
        FolderSource(tmp_path / "no-such-night")


def test_folder_gone_before_arrivals_is_an_input_error(tmp_path):
    night = tmp_path / "night"
    night.mkdir()
    source = FolderSource(night)
    night.rmdir()
    with pytest.raises(InputError, match="night"):
        source.arrivals()


def test_a_locked_file_stays_pending_until_it_reads(tmp_path, monkeypatch):
    calls = []

    def locked_once(path):
        calls.append(path)
        if len(calls) == 1:
            raise PermissionError(13, "the camera program still holds it", str(path))
        return read_frame(path)

    monkeypatch.setattr(folder, "read_frame", locked_once)
    with watching(FolderSource(tmp_path, settle=SETTLE)) as watcher:
        write(tmp_path / "locked.fits", fits_bytes())
        arrival = watcher.next()
    assert (arrival.status, len(calls)) == ("frame", 2)
