"""The guiding log: an SQLite file (WAL) in the run folder, written record by record.

Each write is one committed transaction: a frame with its corrections, an event,
a run; so a crash loses nothing already done, and never leaves a frame without
its corrections. Re-opening the same file appends to it; logs written before the
records were typed read the same (their columns are the records' fields).
"""

from __future__ import annotations

import dataclasses
import json
import sqlite3
import time
from collections.abc import Iterable
from pathlib import Path

from donutguide.guide.records import (
    TABLES,
    CorrectionRecord,
    EventRecord,
    FrameRecord,
    PointingRecord,
    RunRecord,
    create_table,
    values,
)

__all__ = ["Store"]


class Store:
    """One SQLite log file; each write is one committed transaction.

    Written from one thread (the guide loop's); frame rows are numbered by the
    store (`reserve_frame`) so that an event can name its row before it is written.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.connection = sqlite3.connect(self.path)
        self.connection.execute("PRAGMA journal_mode=WAL")
        self.connection.execute("PRAGMA synchronous=NORMAL")
        with self.connection:
            for table in TABLES:
                self.connection.execute(create_table(table))
        self.run: int | None = None
        self._last_frame: int | None = None

    def _insert(self, table: str, record, row: int | None = None) -> int:
        names, given = values(record)
        if row is not None:
            names, given = f"id, {names}", (row, *given)
        marks = ", ".join("?" for _ in given)
        cursor = self.connection.execute(f"INSERT INTO {table} ({names}) VALUES ({marks})", given)
        return int(cursor.lastrowid)

    def start_run(self, settings: dict) -> int:
        """Begin a run with these settings (kept as JSON); return its number."""
        record = RunRecord(time.time(), json.dumps(settings, default=str))
        with self.connection:
            self.run = self._insert("runs", record)
        return self.run

    def reserve_frame(self) -> int:
        """The row number the next frame will be written at."""
        if self._last_frame is None:
            last = self.connection.execute("SELECT MAX(id) FROM frames").fetchone()[0]
            self._last_frame = int(last or 0)
        self._last_frame += 1
        return self._last_frame

    def write_frame(
        self,
        frame: FrameRecord,
        corrections: Iterable[CorrectionRecord] = (),
        row: int | None = None,
    ) -> int:
        """Write a frame and its corrections (their ``frame`` set to its row) at once."""
        with self.connection:
            row = self._insert("frames", frame, row)
            for correction in corrections:
                self._insert("corrections", dataclasses.replace(correction, frame=row))
        if self._last_frame is not None:
            self._last_frame = max(self._last_frame, row)
        return row

    def write_event(self, event: EventRecord) -> None:
        """Write one event of the night."""
        with self.connection:
            self._insert("events", event)

    def write_pointing(self, pointing: PointingRecord) -> None:
        """Write the calibration a new reference's field is guided with."""
        with self.connection:
            self._insert("pointings", pointing)

    def has_file(self, file: str) -> bool:
        """Whether a frame from ``file`` was logged in any run of this log."""
        return (
            self.connection.execute(
                "SELECT 1 FROM frames WHERE file = ? LIMIT 1", (file,)
            ).fetchone()
            is not None
        )

    def rows(self, table: str, run: int | None = None) -> list[sqlite3.Row]:
        """All rows of ``table`` (of one run where it has one), oldest first."""
        self.connection.row_factory = sqlite3.Row
        try:
            if run is None or table == "corrections":
                return list(self.connection.execute(f"SELECT * FROM {table} ORDER BY id"))
            return list(
                self.connection.execute(f"SELECT * FROM {table} WHERE run = ? ORDER BY id", (run,))
            )
        finally:
            self.connection.row_factory = None

    def summary(self, run: int | None = None) -> dict:
        """Frames, rejections and RMS of the trusted shifts of a run (default: the last)."""
        run = (
            run
            if run is not None
            else self.connection.execute("SELECT MAX(id) FROM runs").fetchone()[0]
        )
        rows = self.connection.execute(
            "SELECT x, y, ok FROM frames WHERE run = ? AND x IS NOT NULL", (run,)
        ).fetchall()
        good = [(x, y) for x, y, ok in rows if ok]
        rms = (sum(x * x + y * y for x, y in good) / len(good)) ** 0.5 if good else float("nan")
        return {"run": run, "frames": len(rows), "rejected": len(rows) - len(good), "rms_px": rms}

    def close(self) -> None:
        self.connection.close()
