"""The guiding log: an SQLite file (WAL) in the run folder, written row by row.

Every frame, every correction and every state change is committed as it
happens, synchronously, so a crash or a power cut loses nothing already done, and
a full disk delays rows without losing them. Re-opening the same file appends to it.
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Callable
from pathlib import Path

from donutguide.guide.pending import PendingWrites

__all__ = ["Store"]

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY, started REAL NOT NULL, settings TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS frames (
    id INTEGER PRIMARY KEY, run INTEGER NOT NULL REFERENCES runs(id),
    file TEXT, t_start REAL, exposure REAL, x REAL, y REAL, ok INTEGER NOT NULL,
    reason TEXT, sigma_x REAL, sigma_y REAL, flux_ratio REAL, similarity REAL,
    state TEXT, reference TEXT
);
CREATE TABLE IF NOT EXISTS corrections (
    id INTEGER PRIMARY KEY, frame INTEGER NOT NULL REFERENCES frames(id), axis TEXT NOT NULL,
    mode TEXT, requested_ms REAL, sent_ms REAL, applied_ms REAL, direction TEXT,
    clamped INTEGER, note TEXT
);
CREATE TABLE IF NOT EXISTS events (
    id INTEGER PRIMARY KEY, run INTEGER NOT NULL REFERENCES runs(id), t REAL, wall REAL,
    state TEXT, message TEXT
);
"""


class Store:
    """One SQLite log file; each method call is one committed transaction.

    Commits are synchronous (``synchronous=FULL``): a row written survives a power
    cut. A write the disk refuses (full) is kept and written with the next ones, in
    order (`PendingWrites`); ``on_problem`` is told once, and again when writing works.
    """

    def __init__(self, path: str | Path, on_problem: Callable[[str], None] | None = None):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.connection = sqlite3.connect(self.path)
        self.connection.execute("PRAGMA journal_mode=WAL")
        self.connection.execute("PRAGMA synchronous=FULL")
        self.connection.executescript(_SCHEMA)
        self.connection.commit()
        self.run: int | None = None
        self.pending = PendingWrites(self.connection, on_problem or (lambda message: None))
        self._last = {
            table: int(self.connection.execute(f"SELECT MAX(id) FROM {table}").fetchone()[0] or 0)
            for table in ("runs", "frames")
        }

    @property
    def on_problem(self) -> Callable[[str], None]:
        """Told when the log cannot be written, and when it can again."""
        return self.pending.on_problem

    @on_problem.setter
    def on_problem(self, tell: Callable[[str], None]) -> None:
        self.pending.on_problem = tell

    def _row(self, table: str) -> int:
        """The number of the next row of ``table`` (known before the row is written)."""
        self._last[table] += 1
        return self._last[table]

    def _insert(self, table: str, values: dict) -> None:
        names = ", ".join(values)
        marks = ", ".join("?" for _ in values)
        self.pending.write([(f"INSERT INTO {table} ({names}) VALUES ({marks})", values.values())])

    def start_run(self, settings: dict) -> int:
        self.run = self._row("runs")
        settings = json.dumps(settings, default=str)
        self._insert("runs", {"id": self.run, "started": time.time(), "settings": settings})
        return self.run

    def frame(self, **values) -> int:
        values.setdefault("run", self.run)
        row = self._row("frames")
        self._insert("frames", {"id": row, **values})
        return row

    def correction(self, **values) -> None:
        self._insert("corrections", values)

    def event(self, t: float, state: str, message: str) -> None:
        values = {"run": self.run, "t": t, "wall": time.time(), "state": state, "message": message}
        self._insert("events", values)

    def has_file(self, file: str) -> bool:
        """Whether a frame from ``file`` was logged in any run of this log (or waits to be)."""
        waiting = any(
            sql.startswith("INSERT INTO frames") and file in tuple(parameters)
            for transaction in self.pending.waiting
            for sql, parameters in transaction
        )
        return (
            waiting
            or self.connection.execute(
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
        unmeasured = self.connection.execute(
            "SELECT COUNT(*) FROM frames WHERE run = ? AND x IS NULL"
            " AND COALESCE(reason, '') NOT LIKE 'reference%'",
            (run,),
        ).fetchone()[0]
        return {
            "run": run,
            "frames": len(rows),
            "rejected": len(rows) - len(good),
            "unmeasured": int(unmeasured),
            "rms_px": rms,
        }

    def close(self) -> None:
        """Write what waits (a last try) and close; what still cannot be written is said."""
        if not self.pending.flush():
            count = len(self.pending.waiting)
            self.on_problem(f"{count} row(s) of the guide log could not be written: disk full")
        self.connection.close()
