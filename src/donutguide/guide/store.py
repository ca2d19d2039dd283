"""The guiding log: an SQLite file (WAL) in the run folder, written row by row.

Every frame, every correction and every state change is committed as it
happens, so a crash loses nothing already done. Re-opening the same file
appends to it.
"""

from __future__ import annotations

import json
import sqlite3
import time
from pathlib import Path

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
CREATE TABLE IF NOT EXISTS pointings (
    id INTEGER PRIMARY KEY, run INTEGER NOT NULL REFERENCES runs(id), t REAL,
    calibration TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS events (
    id INTEGER PRIMARY KEY, run INTEGER NOT NULL REFERENCES runs(id), t REAL, wall REAL,
    state TEXT, message TEXT
);
"""


class Store:
    """One SQLite log file; each method call is one committed transaction."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.connection = sqlite3.connect(self.path)
        self.connection.execute("PRAGMA journal_mode=WAL")
        self.connection.execute("PRAGMA synchronous=NORMAL")
        self.connection.executescript(_SCHEMA)
        self.connection.commit()
        self.run: int | None = None

    def start_run(self, settings: dict) -> int:
        with self.connection:
            cursor = self.connection.execute(
                "INSERT INTO runs (started, settings) VALUES (?, ?)",
                (time.time(), json.dumps(settings, default=str)),
            )
        self.run = int(cursor.lastrowid)
        return self.run

    def frame(self, **values) -> int:
        values.setdefault("run", self.run)
        names = ", ".join(values)
        marks = ", ".join("?" for _ in values)
        with self.connection:
            cursor = self.connection.execute(
                f"INSERT INTO frames ({names}) VALUES ({marks})", tuple(values.values())
            )
        return int(cursor.lastrowid)

    def correction(self, **values) -> None:
        names = ", ".join(values)
        marks = ", ".join("?" for _ in values)
        with self.connection:
            self.connection.execute(
                f"INSERT INTO corrections ({names}) VALUES ({marks})", tuple(values.values())
            )

    def pointing(self, t: float, calibration: dict) -> None:
        """The calibration in use from ``t`` on (a new field, declination or pier side)."""
        with self.connection:
            self.connection.execute(
                "INSERT INTO pointings (run, t, calibration) VALUES (?, ?, ?)",
                (self.run, t, json.dumps(calibration)),
            )

    def event(self, t: float, state: str, message: str) -> None:
        with self.connection:
            self.connection.execute(
                "INSERT INTO events (run, t, wall, state, message) VALUES (?, ?, ?, ?, ?)",
                (self.run, t, time.time(), state, message),
            )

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
