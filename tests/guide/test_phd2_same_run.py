"""The live PHD2 log and the export of the same run's log agree on every frame's row:
the distance from the lock in effect (a dither moves it), and the drop codes; through
drops, a lost field and a new reference the two files are the same bytes."""

from __future__ import annotations

import json
import re

from donutguide.guide.phd2 import export_phd2
from donutguide.guide.phd2_live import LivePHD2Log
from donutguide.guide.settle import Settle
from donutguide.sources import SimulatedCamera
from tests.guide.test_remote import Rig


def _rows(text: str) -> list[list[str]]:
    """Each frame row's columns: number, dx, dy for a guided one; number, code for a DROP."""
    rows = []
    for line in text.splitlines():
        if not re.match(r"\d+,", line):
            continue
        cells = line.split(",")
        rows.append([cells[0], cells[17]] if cells[2] == '"DROP"' else [cells[0], *cells[3:5]])
    return rows


def test_the_live_log_and_the_export_give_the_same_rows_after_a_dither(tmp_path):
    rig = Rig(tmp_path)
    search = rig.guider.settings.max_shift
    logged = {"control": {}, "optics": {"plate_scale": 1.0}, "max_shift": search}
    live = LivePHD2Log(tmp_path, logged)
    rig.guider.events.subscribe(live)
    rig.frames(10)
    rig.ask(rig.control.dither, 5.0, False, Settle(pixels=1.0, time=20.0, timeout=200.0))
    rig.frames(6)
    live.close()
    exported = tmp_path / "export.txt"
    export_phd2(rig.guider.store, exported, plate_scale=1.0)
    seen, made = _rows(live.path.read_text()), _rows(exported.read_text())
    assert len(seen) >= 15 and seen == made
    for text in (live.path.read_text(), exported.read_text()):  # the search, not 0
        assert f"Search region = {search:.0f} px" in text and search > 0
    after = [row for row in seen[-4:] if len(row) == 3]
    assert after and all(abs(float(dx)) < 1.0 and abs(float(dy)) < 1.0 for _, dx, dy in after)


def test_a_night_with_drops_lost_stars_and_a_new_reference_exports_to_the_same_bytes(tmp_path):
    rig = Rig(tmp_path)
    store = rig.guider.store
    logged = json.loads(store.rows("runs")[-1]["settings"])  # the run's, as the export reads
    live = LivePHD2Log(tmp_path, {**logged, "optics": {"plate_scale": 1.0}}, store.started)
    rig.guider.events.subscribe(live)
    rig.frames(8)
    rig.guider.unreadable(rig.mount.now, "broken.fits", "not a FITS file")
    rig.ask(rig.control.dither, 4.0, False, Settle(pixels=1.0, time=20.0, timeout=200.0))
    other = SimulatedCamera(rig.mount, angle=20.0, exposure=10.0, readout=2.0, seed=9)
    for _ in range(6):  # another field: refused, then its stars lost, a new reference
        frame, truth = other.expose()
        rig.guider.step(frame, truth["start"], other.exposure)
    ended = rig.mount.now
    store.end_run(ended)
    live.close(ended)
    exported = tmp_path / "export.txt"
    export_phd2(store, exported, plate_scale=1.0)
    text = live.path.read_text()
    for said in ('"DROP"', "DITHER by", "the stars of the reference are lost"):
        assert said in text
    assert "INFO: new reference from this frame (sim-" in text  # the same key: one section
    assert exported.read_bytes() == live.path.read_bytes()
