"""PHD2 Log Viewer's reading of a guide log, written from its source.

agalasso/phdlogview ``logparser.cpp`` (LogParser::Parse, ParseEntry, ParseMount,
GetDbl, CalcStats), in the few rules that decide what the viewer shows: the
header keys it looks for (with their defaults when absent), the row columns
(a row is read from its first 253 characters), which frames it includes
(``StarWasFound``: error code 0 or 1), the direction signs (W and S negative),
the per-axis RMS (population standard deviation of the raw distances of the
included frames) and a section's duration (the last row's time).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

__all__ = ["Entry", "Session", "ViewerLog", "read_log"]


@dataclass
class Entry:
    frame: int
    dt: float
    mount: str
    dx: float
    dy: float
    raraw: float
    decraw: float
    raguide: float
    decguide: float
    radur: int
    decdur: int
    mass: int
    snr: float
    err: int
    info: str
    included: bool
    guiding: bool


@dataclass
class Session:
    starts: str
    header: list[str] = field(default_factory=list)
    x_angle: float = 0.0
    x_rate: float = 1.0
    y_angle: float = math.pi / 2
    y_rate: float = 1.0
    pixel_scale: float = 1.0
    declination: float = 0.0
    entries: list[Entry] = field(default_factory=list)
    infos: list[str] = field(default_factory=list)
    duration: float = 0.0

    def rms(self) -> tuple[float, float]:
        """CalcStats: RA and Dec RMS of the included frames (px)."""
        used = [e for e in self.entries if e.included]

        def rms(values):
            n = len(values)
            return math.sqrt(n * sum(v * v for v in values) - sum(values) ** 2) / n if n else 0.0

        return rms([e.raraw for e in used]), rms([e.decraw for e in used])


@dataclass
class ViewerLog:
    version: str = ""
    sessions: list[Session] = field(default_factory=list)


def _number(text: str) -> float | None:
    """strtod: the longest leading number, or None."""
    match = re.match(r"\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?", text)
    return float(match.group(0)) if match else None


def _get(line: str, key: str, default: float) -> float:
    """GetDbl: the number just after ``key``, or ``default``."""
    at = line.find(key)
    if at < 0:
        return default
    value = _number(line[at + len(key) :])
    return default if value is None else value


def _entry(line: str, guiding: bool) -> Entry | None:
    """ParseEntry on the first 253 characters, with its two sentinel commas."""
    fields = (line[:253] + ",,").split(",")
    try:
        frame, dt = int(fields[0]), float(fields[1])
    except ValueError:
        return None
    numbers = [float(f) if f else 0.0 for f in fields[3:9]]
    radur = int(fields[9]) if fields[9] else 0
    radur = -radur if fields[10].startswith("W") else radur
    decdur = int(fields[11]) if fields[11] else 0
    decdur = -decdur if fields[12].startswith("S") else decdur
    err = int(fields[17]) if fields[17] else 0
    info = fields[18][1:-1] if len(fields[18]) >= 2 else fields[18]
    return Entry(
        frame, dt, fields[2].strip('"'), *numbers, radur, decdur,
        int(float(fields[15])) if fields[15] else 0, float(fields[16]) if fields[16] else 0.0,
        err, info, included=err in (0, 1), guiding=guiding,
    )  # fmt: skip


def _header_line(session: Session, line: str) -> bool:
    """One header line; returns whether it was the Mount line with guiding enabled."""
    enabled = False
    if line.startswith("Mount = "):
        session.x_angle = _get(line, ", xAngle = ", 0.0)
        session.x_rate = _get(line, ", xRate = ", 1.0)
        session.y_angle = _get(line, ", yAngle = ", math.pi / 2)
        session.y_rate = _get(line, ", yRate = ", 1.0)
        session.x_rate *= 1000.0 if session.x_rate < 0.05 else 1.0
        session.y_rate *= 1000.0 if session.y_rate < 0.05 else 1.0
        enabled = ", guiding enabled, " in line
    elif line.startswith("Pixel scale = "):
        session.pixel_scale = _get(line, "Pixel scale = ", 1.0)
    elif line.startswith("RA = "):
        session.declination = math.radians(_get(line, " hr, Dec = ", 0.0))
    session.header.append(line)
    return enabled


def read_log(text: str) -> ViewerLog:
    """LogParser::Parse, for the guiding sections."""
    log = ViewerLog()
    state, session, enabled = "skip", None, False
    for line in (raw.rstrip(" \r\n\t") for raw in text.split("\n")):
        if state == "skip":
            if line.startswith("Guiding Begins at "):
                session = Session(line[len("Guiding Begins at ") :])
                log.sessions.append(session)
                state, enabled = "header", False
            elif line.startswith("PHD2 version "):
                end = line.find(", Log version ")
                log.version = line[len("PHD2 version ") : end if end >= 0 else None]
        elif state == "header":
            if line.startswith("Frame,Time,mount"):
                state = "guiding"
            else:
                enabled = _header_line(session, line) or enabled
        elif state == "guiding":
            if not line.strip() or line.startswith("Guiding Ends"):
                session.duration = session.entries[-1].dt if session.entries else 0.0
                state, session = "skip", None
            elif "1" <= line[0] <= "9":
                entry = _entry(line, enabled)
                if entry is not None:
                    if not entry.included:
                        session.infos.append(entry.info or "Frame dropped")
                    session.entries.append(entry)
            elif line.startswith("INFO: "):
                session.infos.append(line[len("INFO: ") :])
    if session is not None and session.entries:
        session.duration = session.entries[-1].dt
    return log
