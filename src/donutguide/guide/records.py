"""The guide log's rows as typed records; the SQLite schema is derived from them.

One frozen dataclass per table: a field is a column (``int`` and ``bool`` as
INTEGER, ``float`` as REAL, ``str`` as TEXT), ``None`` allowed where the type says
so. A misspelt column is an error where the record is built, not an SQL error.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass

__all__ = [
    "TABLES",
    "CorrectionRecord",
    "EventRecord",
    "FrameRecord",
    "PointingRecord",
    "RunRecord",
    "create_table",
    "missing_columns",
    "values",
]

_SQL_TYPES = {int: "INTEGER", bool: "INTEGER", float: "REAL", str: "TEXT"}


@dataclass(frozen=True)
class RunRecord:
    """One run of the guider: when it started, its settings (JSON), and when it ended
    (None while it runs, and in logs older than the column)."""

    started: float
    settings: str
    ended: float | None = None


@dataclass(frozen=True, kw_only=True)
class FrameRecord:
    """One frame: its measurement (``x``, ``y`` None when there was none; ``rotation``
    in degrees and ``scale`` of the field against the reference), whether it was
    trusted (``ok``), and why not (``reason``); for a frame used, its error from the
    lock position along the mount's axes as the guider saw it (``ra_px``, ``dec_px``:
    the calibration of its pointing, pier side included) and in the frame (``dx``,
    ``dy``); ``used`` 1 when it was corrected from, 0 when measured but not (refused,
    held back, not guiding), None when nothing was measured (unreadable, skipped);
    ``settling`` 1 for a frame while settling (logs before the settle events said it
    with their frame: newer logs leave it NULL, settling is told by the ``SettleBegin``
    and ``SettleDone`` events alone); ``star_mass``, ``star_snr``, ``star_hfd`` the
    guide star's numbers (`donutguide.guide.events.GuideStar`), None where no star was
    found (and in older logs). Keyword-only: the columns
    keep the order of the first logs, new ones last (added to an older log when it
    opens)."""

    run: int
    file: str | None = None
    t_start: float | None = None
    exposure: float | None = None
    x: float | None = None
    y: float | None = None
    ok: int
    reason: str | None = None
    sigma_x: float | None = None
    sigma_y: float | None = None
    flux_ratio: float | None = None
    similarity: float | None = None
    state: str | None = None
    reference: str | None = None
    rotation: float | None = None
    scale: float | None = None
    ra_px: float | None = None
    dec_px: float | None = None
    dx: float | None = None
    dy: float | None = None
    used: int | None = None
    settling: int | None = None
    significance_x: float | None = None
    significance_y: float | None = None
    star_mass: float | None = None
    star_snr: float | None = None
    star_hfd: float | None = None


@dataclass(frozen=True)
class CorrectionRecord:
    """One axis's pulse (see `donutguide.guide.events.Correction`): a frame's correction,
    or a pulse not tied to a frame (``frame`` 0, its ``run`` and time ``t`` given), with
    what asked for it (``source``: ``"guide"``, ``"dither"``...; NULL in older logs)."""

    frame: int
    axis: str
    mode: str | None = None
    requested_ms: float | None = None
    sent_ms: float | None = None
    applied_ms: float | None = None
    direction: str | None = None
    clamped: int | None = None
    note: str | None = None
    source: str | None = None
    run: int | None = None
    t: float | None = None


@dataclass(frozen=True)
class EventRecord:
    """Something said during the night, at the night's time ``t`` (and ``wall``).

    ``kind`` names the event (`donutguide.guide.events`) and ``data`` holds its fields
    (JSON) so that it can be told again (`donutguide.guide.stored`); ``after_frame`` is
    the last frame row written before it (0 for none): the order the guider told them.
    Older logs have neither for every row (NULL).
    """

    run: int
    t: float | None = None
    wall: float | None = None
    state: str | None = None
    message: str | None = None
    kind: str | None = None
    data: str | None = None
    after_frame: int | None = None


@dataclass(frozen=True)
class PointingRecord:
    """The calibration (JSON) the guider guides a new reference's field with, from ``t``."""

    run: int
    t: float | None = None
    calibration: str = "{}"


_REFERENCES = {
    ("frames", "run"): "runs",
    ("events", "run"): "runs",
    ("pointings", "run"): "runs",
    ("corrections", "frame"): "frames",
}
TABLES: dict[str, type] = {
    "runs": RunRecord,
    "frames": FrameRecord,
    "corrections": CorrectionRecord,
    "events": EventRecord,
    "pointings": PointingRecord,
}
"""Table name -> its record type, in the order they are created."""


def _column(table: str, field: dataclasses.Field, hints: dict) -> str:
    hint = hints[field.name]
    optional = type(None) in typing.get_args(hint)
    kind = next(t for t in (*typing.get_args(hint), hint) if t in _SQL_TYPES)
    text = f"{field.name} {_SQL_TYPES[kind]}"
    if not optional:
        text += " NOT NULL"
    if (table, field.name) in _REFERENCES:
        text += f" REFERENCES {_REFERENCES[table, field.name]}(id)"
    return text


def create_table(table: str) -> str:
    """The ``CREATE TABLE IF NOT EXISTS`` statement of ``table`` from its record type."""
    record = TABLES[table]
    hints = typing.get_type_hints(record)
    columns = [_column(table, field, hints) for field in dataclasses.fields(record)]
    return f"CREATE TABLE IF NOT EXISTS {table} (id INTEGER PRIMARY KEY, {', '.join(columns)})"


def missing_columns(table: str, present: set[str]) -> list[str]:
    """``ALTER TABLE`` statements adding the columns of ``table`` an older log lacks.

    Only columns that may be NULL are ever added after the first logs, so the rows
    already written read as "not recorded then".
    """
    record = TABLES[table]
    hints = typing.get_type_hints(record)
    return [
        f"ALTER TABLE {table} ADD COLUMN {_column(table, field, hints)}"
        for field in dataclasses.fields(record)
        if field.name not in present
    ]


def values(record) -> tuple[str, tuple]:
    """The column names (``"a, b"``) and the values of ``record``, for an INSERT."""
    names = ", ".join(field.name for field in dataclasses.fields(record))
    return names, dataclasses.astuple(record)
