"""The guide log on a full disk (a small tmpfs): rows wait in order, none lost or doubled."""

from __future__ import annotations

import sqlite3

from donutguide.guide.records import CorrectionRecord, EventRecord, FrameRecord
from donutguide.guide.store import Store
from tests.faults.disk import fill, small_disk


def test_rows_refused_by_a_full_disk_are_written_in_order_once_it_has_room(tmp_path):
    said: list[str] = []
    with small_disk(tmp_path / "disk"):
        store = Store(tmp_path / "disk" / "guide.sqlite", on_problem=said.append)
        run = store.start_run({"night": 1})
        first = store.write_frame(FrameRecord(run=run, file="a.fits", ok=1))
        filler = fill(tmp_path / "disk")
        rows = [
            store.write_frame(
                FrameRecord(run=run, file=f"b-{k}.fits", ok=1, reason="x" * 2000),
                [CorrectionRecord(frame=0, axis="ra", requested_ms=10.0)],
            )
            for k in range(20)
        ]
        store.write_event(EventRecord(run=run, t=1.0, message="still measuring"))
        assert store.pending.waiting  # the disk refused them
        assert store.has_file("b-3.fits")  # a file waiting to be logged is not read again
        assert len(said) == 1 and "cannot be written" in said[0]
        filler.unlink()
        store.write_event(EventRecord(run=run, t=2.0, message="room again"))
        assert not store.pending.waiting
        store.close()
        with sqlite3.connect(tmp_path / "disk" / "guide.sqlite") as connection:
            frames = connection.execute("SELECT id, file FROM frames ORDER BY id").fetchall()
            corrections = connection.execute("SELECT frame FROM corrections").fetchall()
            events = connection.execute("SELECT message FROM events ORDER BY id").fetchall()
        connection.close()
    assert [row for row, _ in frames] == [first, *rows]
    assert [file for _, file in frames] == ["a.fits"] + [f"b-{k}.fits" for k in range(20)]
    assert corrections == [(row,) for row in rows]
    assert events == [("still measuring",), ("room again",)]
    assert "written again" in said[-1]
