"""The guiding log: an SQLite file (WAL) in the run folder, written record by record.

Each write is one committed transaction: a frame with its corrections, an event,
a run; commits are synchronous, so a crash or a power cut loses nothing already
done, and a frame is never left without its corrections. A write that a full disk
refuses waits, in order, and is written as soon as there is room (`PendingWrites`).
Re-opening the same file appends to it; logs written before the records were typed
read the same (their columns are the records' fields), and an older log gains the
columns added since (``rotation``, ``scale``, ``ra_px``, ``dec_px``, a correction's
``source``, ``run``, ``t``: NULL in its rows)
when it opens.
"""

from __future__ import annotations

import dataclasses
import json
import sqlite3
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from donutguide.guide.pending import PendingWrites
from donutguide.guide.records import (
    TABLES,
    CorrectionRecord,
    EventRecord,
    FrameRecord,
    PointingRecord,
    RunRecord,
    create_table,
    missing_columns,
    values,
)
from donutguide.guide.rms import counted, guide_rms
from donutguide.guide.stored import settling_rows

__all__ = ["Store"]


class Store:
    """One SQLite log file; each write is one committed transaction.

    Written from one thread (the guide loop's); frame rows are numbered by the
    store (`reserve_frame`) so that an event can name its row before it is written.
    """

    def __init__(self, path: str | Path, on_problem: Callable[[str], None] | None = None):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.connection = sqlite3.connect(self.path)
        self.connection.execute("PRAGMA journal_mode=WAL")
        self.connection.execute("PRAGMA synchronous=FULL")  # a commit survives a power cut
        with self.connection:
            for table in TABLES:
                self.connection.execute(create_table(table))
                present = {row[1] for row in self.connection.execute(f"PRAGMA table_info({table})")}
                for statement in missing_columns(table, present):
                    self.connection.execute(statement)
        self.run: int | None = None
        self.started: float | None = None  # when this run started (unix s)
        self._last_frame: int | None = None
        self._written = 0  # the last frame row written (or waiting to be)
        self.pending = PendingWrites(self.connection, on_problem or (lambda message: None))

    @property
    def on_problem(self) -> Callable[[str], None]:
        """Told when the log cannot be written (a full disk), and when it can again."""
        return self.pending.on_problem

    @on_problem.setter
    def on_problem(self, tell: Callable[[str], None]) -> None:
        self.pending.on_problem = tell

    @staticmethod
    def _insert(table: str, record, row: int | None = None) -> tuple[str, tuple]:
        """The INSERT statement of ``record`` (at row ``row`` when given)."""
        names, given = values(record)
        if row is not None:
            names, given = f"id, {names}", (row, *given)
        marks = ", ".join("?" for _ in given)
        return f"INSERT INTO {table} ({names}) VALUES ({marks})", given

    def start_run(self, settings: dict) -> int:
        """Begin a run with these settings (kept as JSON); return its number."""
        self.started = time.time()
        record = RunRecord(self.started, json.dumps(settings, default=str))
        last = self.connection.execute("SELECT MAX(id) FROM runs").fetchone()[0]
        waiting = sum(
            sql.startswith("INSERT INTO runs") for t in self.pending.waiting for sql, _ in t
        )
        self.run = int(last or 0) + waiting + 1
        self.pending.write([self._insert("runs", record, self.run)])
        return self.run

    def end_run(self, when: float) -> None:
        """Say when this run ended (unix s)."""
        if self.run is not None:
            self.pending.write([("UPDATE runs SET ended = ? WHERE id = ?", (when, self.run))])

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
        row = self.reserve_frame() if row is None else row
        statements = [self._insert("frames", frame, row)]
        statements += [
            self._insert("corrections", dataclasses.replace(correction, frame=row))
            for correction in corrections
        ]
        self.pending.write(statements)
        self._last_frame = max(self._last_frame or 0, row)
        self._written = row
        return row

    def write_pulses(self, corrections: Iterable[CorrectionRecord]) -> None:
        """Write pulses not tied to a frame (their ``frame`` 0) at once."""
        rows = [dataclasses.replace(c, frame=0, run=self.run) for c in corrections]
        if rows:
            self.pending.write([self._insert("corrections", row) for row in rows])

    def write_event(self, event: EventRecord) -> None:
        """Write one event of the night (``after_frame``: the last frame row written)."""
        event = dataclasses.replace(event, after_frame=self._written)
        self.pending.write([self._insert("events", event)])

    def write_pointing(self, pointing: PointingRecord) -> None:
        """Write the calibration a new reference's field is guided with."""
        self.pending.write([self._insert("pointings", pointing)])

    def has_file(self, file: str) -> bool:
        """Whether a frame from ``file`` was logged in any run of this log (or waits to be)."""
        waiting = any(
            sql.startswith("INSERT INTO frames") and file in parameters
            for transaction in self.pending.waiting
            for sql, parameters in transaction
        )
        return waiting or (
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
        """A run's counts and RMS (default: the last run).

        ``frames`` measured (trusted or not), ``rejected`` of them not trusted,
        ``unmeasured`` files that gave no measurement (unreadable, skipped by an error),
        ``guided`` the frames the RMS counts and ``rms_ra_px``, ``rms_dec_px``,
        ``rms_px``: PHD2's RMS of their distances from the lock along the mount's axes
        (`donutguide.guide.rms`; NaN for fewer than two frames).
        """
        run = (
            run
            if run is not None
            else self.connection.execute("SELECT MAX(id) FROM runs").fetchone()[0]
        )
        frames = [f for f in self.rows("frames", run) if (f["reason"] or "") != "reference"]
        settling = settling_rows(frames, self.rows("events", run))
        names = ("x", "ok", "used", "settling", "state", "reason", "ra_px", "dec_px", "similarity")
        rows = [
            tuple(f["id"] in settling if name == "settling" else f[name] for name in names)
            for f in frames
        ]
        measured = [row for row in rows if _measured_row(*row[:3], row[8])]
        good = [row for row in measured if row[1]]
        rms = guide_rms((row[6], row[7]) for row in good if _guided(*row[1:6]))
        nan = float("nan")
        return {
            "run": run,
            "frames": len(measured),
            "rejected": len(measured) - len(good),
            "unmeasured": len(rows) - len(measured),
            "guided": rms["count"],
            "rms_ra_px": nan if rms["first"] is None else rms["first"],
            "rms_dec_px": nan if rms["second"] is None else rms["second"],
            "rms_px": nan if rms["total"] is None else rms["total"],
        }

    def close(self) -> None:
        """Write what waits (a last try) and close; what still cannot be written is said."""
        if not self.pending.flush():
            count = len(self.pending.waiting)
            self.on_problem(f"{count} write(s) to the guide log were lost: the disk stayed full")
        self.connection.close()


def _measured_row(x, ok, used, similarity) -> bool:
    """Whether a frame row holds a measurement (a log older than ``used``: its numbers)."""
    return used is not None or x is not None or similarity is not None


def _guided(ok, used, settling, state, reason) -> bool:
    """Whether a trusted frame row counts in the RMS (an older log: by its state)."""
    if used is None:  # a log older than the column: corrected from in these states
        used = not reason and state in ("guiding", "pull-in")
    return counted(bool(used), bool(settling))
