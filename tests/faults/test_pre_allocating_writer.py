"""A camera program that writes the file at full size first, under a real `donutguide guide`.

The file holds its header and zeros at once; the pixels are filled in over a few seconds,
each pause longer than the settle time. One exposure must give one frame row, measured
from the finished pixels, and no correction may come from the partial ones.
"""

from __future__ import annotations

import io
import time

import numpy as np
from astropy.io import fits

from tests.faults.observatory import frames, guided, observatory, write

_CHUNKS = 6
_PAUSE = 0.6  # s, three times the settle time of the dry-run observatory


def _fill_in(path, image: np.ndarray, header: dict) -> None:
    hdu = fits.PrimaryHDU(image.astype(np.float32), fits.Header(header))
    buffer = io.BytesIO()
    hdu.writeto(buffer)
    content = buffer.getvalue()
    data_at = len(hdu.header.tostring())
    path.write_bytes(content[:data_at] + bytes(len(content) - data_at))
    step = -(-(len(content) - data_at) // _CHUNKS)
    for start in range(data_at, len(content), step):
        time.sleep(_PAUSE)
        with open(path, "r+b") as handle:
            handle.seek(start)
            handle.write(content[start : start + step])


def test_one_pre_allocated_exposure_is_one_row_from_the_finished_pixels(tmp_path):
    config = observatory(tmp_path)
    watched = tmp_path / "frames"
    reference, frame = frames()
    with guided(config, reference) as guiding:
        _fill_in(watched / "b-preallocated.fits", frame, {"OBJECT": "F"})
        write(watched / "c-after.fits", frame, {"OBJECT": "F"})  # rows come in order
        guiding.wait_for(3)
        time.sleep(2.0)  # room for any late extra row
    rows = guiding.rows("SELECT id, file, ok, x, y, reason FROM frames")
    mine = [row for row in rows if row[1].endswith("/b-preallocated.fits")]
    assert len(mine) == 1, rows
    _, _, ok, x, y, reason = mine[0]
    assert ok == 1 and abs(x - 1.5) < 0.05 and abs(y + 0.75) < 0.05, reason
    assert len(rows) == 3, rows
