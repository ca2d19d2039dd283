"""PHD2's guide log, written as PHD2 writes it, one record at a time.

The format is that of PHD2's ``guidinglog.cpp`` (log version 2.5), so that
PHD2 Log Viewer and the other readers of PHD2 logs read donutguide's nights:
a version line, then per guiding period a ``Guiding Begins at`` section with
its header (profile, camera, exposure, mount with the calibration's angles and
rates, algorithms, limits, pointing, lock position), one row per frame,
``INFO:`` lines, ``Guiding Ends at``; and ``Log closed at`` at the end.

PHD2's conventions, which differ from donutguide's own:

- distances are the star's error from the lock position along the mount's axes,
  in pixels: positive RA is corrected by a West pulse, positive Dec by a South
  pulse; the guide distance has the sign of the raw distance it corrects;
- a frame that is not used is a ``"DROP"`` row with an error code >= 2 (PHD2's
  star-finding codes; 0 and 1 are frames the viewers count as good);
- times are local time; ``Time`` is seconds since the section began;
- rates are px/s and angles degrees (``xAngle``: the direction the star moves
  opposite to a West pulse; ``yAngle``: the direction it moves under a North pulse).

`GuideLogWriter` takes the records; `phd2.export_phd2` feeds it from the SQLite
log and `phd2_live.LivePHD2Log` from the guider's event stream.
"""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass
from typing import TextIO

import numpy as np

from donutguide import __version__
from donutguide.guide.calibration import Calibration

__all__ = [
    "COLUMNS",
    "PHD2_VERSION",
    "STAR_ERROR",
    "STAR_LOWSNR",
    "Axes",
    "GuideLogWriter",
    "Section",
    "StepRow",
    "axes_of",
    "file_name",
    "local_stamp",
    "settling_words",
    "short_status",
]

PHD2_VERSION = "2.6.13"
LOG_VERSION = "2.5"
COLUMNS = (
    "Frame,Time,mount,dx,dy,RARawDistance,DECRawDistance,RAGuideDistance,DECGuideDistance,"
    "RADuration,RADirection,DECDuration,DECDirection,XStep,YStep,StarMass,SNR,ErrorCode"
)
STAR_LOWSNR = 2  # PHD2: the star was not found with confidence (our: shift not trusted)
STAR_ERROR = 6  # PHD2: no star at all (our: the frame could not be read or measured)
_STATUS_LENGTH = 80  # PHD2 Log Viewer reads 253 characters of a row


def local_stamp(seconds: float) -> str:
    """``YYYY-MM-DD HH:MM:SS`` in local time, as PHD2 writes its times."""
    return dt.datetime.fromtimestamp(seconds).strftime("%Y-%m-%d %H:%M:%S")


def file_name(started: float) -> str:
    """PHD2's name for a guide log opened at ``started`` (local time)."""
    return dt.datetime.fromtimestamp(started).strftime("PHD2_GuideLog_%Y-%m-%d_%H%M%S.txt")


def short_status(reason: str) -> str:
    """A reason as a DROP row's status: one line, no commas or quotes, short."""
    text = " ".join(str(reason).replace(",", ";").replace('"', "'").split()) or "frame not used"
    return text if len(text) <= _STATUS_LENGTH else text[: _STATUS_LENGTH - 3] + "..."


@dataclass(frozen=True)
class Axes:
    """The calibration as PHD2 states it, and the mapping of shifts onto its axes.

    ``x_angle``, ``y_angle`` in degrees; ``x_rate``, ``y_rate`` in px/s.
    """

    calibration: Calibration
    x_angle: float
    x_rate: float
    y_angle: float
    y_rate: float

    def raw(self, dx: float, dy: float) -> tuple[float, float]:
        """The star's error (dx, dy px, from the lock) as PHD2's (RA, Dec) raw distances."""
        west_ms, north_ms = -self.calibration.to_mount((dx, dy))  # the pulses that undo it
        return west_ms * self.x_rate / 1000.0, -north_ms * self.y_rate / 1000.0

    def guide(self, axis: str, ms: float, direction: str) -> float:
        """The distance (px, PHD2's sign) a pulse of ``ms`` toward ``direction`` corrects."""
        rate = self.x_rate if axis == "ra" else self.y_rate
        sign = 1.0 if direction in ("W", "S") else -1.0
        return sign * abs(ms) * rate / 1000.0 if direction else 0.0

    def row(self, number: int, at: float, dx: float, dy: float, sent: dict) -> StepRow:
        """The row of frame ``number`` at ``at`` s, its star (dx, dy) px from the lock, and
        ``sent`` pulses ({"ra" or "dec": (ms, direction)}; a direction only if sent)."""
        columns = {}
        for axis in ("ra", "dec"):
            ms, direction = sent.get(axis, (0.0, ""))
            direction = direction if ms > 0 else ""
            columns[f"{axis}_ms"] = ms
            columns[f"{axis}_direction"] = direction
            columns[f"{axis}_guide"] = self.guide(axis, ms, direction)
        return StepRow(number, at, dx, dy, *self.raw(dx, dy), **columns)


def axes_of(calibration: Calibration) -> Axes:
    """PHD2's angles and rates of ``calibration`` (+RA = West, +Dec = North columns)."""
    west, north = calibration.matrix[:, 0], calibration.matrix[:, 1]
    return Axes(
        calibration,
        x_angle=math.degrees(math.atan2(-west[1], -west[0])),
        x_rate=float(np.hypot(*west)) * 1000.0,
        y_angle=math.degrees(math.atan2(north[1], north[0])),
        y_rate=float(np.hypot(*north)) * 1000.0,
    )


@dataclass(frozen=True)
class Section:
    """What the header of one guiding period says.

    ``hour_angle`` in hours and ``ra`` in hours are None when the mount did not
    say; ``focal_length`` (mm) 0 when not known, as PHD2 writes it unset;
    ``search_region`` the largest shift searched for (px).
    """

    started: float
    axes: Axes
    plate_scale: float
    exposure_ms: float
    declination: float | None
    pier_side: str = "unknown"
    focal_length: float = 0.0
    binning: int = 1
    profile: str = "donutguide"
    mount: str = "donutguide"
    camera: str = "science camera (donutguide)"
    frame_size: tuple[int, int] = (0, 0)
    guiding_enabled: bool = True
    min_move_ms: float = 0.0
    max_ms: tuple[float, float] = (0.0, 0.0)
    algorithm: str = "donutguide predictive"
    dec_mode: str = "Auto"
    ra: float | None = None
    hour_angle: float | None = None
    lock: tuple[float, float] = (0.0, 0.0)
    search_region: float = 0.0


@dataclass(frozen=True)
class StepRow:
    """One guided frame: PHD2's columns (distances in px, durations in ms)."""

    number: int
    time: float
    dx: float
    dy: float
    ra_raw: float
    dec_raw: float
    ra_guide: float = 0.0
    dec_guide: float = 0.0
    ra_ms: float = 0.0
    ra_direction: str = ""
    dec_ms: float = 0.0
    dec_direction: str = ""
    mass: float = 0.0
    snr: float = 0.0
    error: int = 0


def _header(section: Section) -> list[str]:
    axes = section.axes
    width, height = section.frame_size
    pointing = (
        (f"RA = {section.ra:.2f} hr" if section.ra is not None else "RA = Unknown hr")
        + (
            f", Dec = {section.declination:.1f} deg"
            if section.declination is not None
            else ", Dec = Unknown deg"  # the mount did not say, nor the frames
        )
        + ", Hour angle = "
        + (f"{section.hour_angle:.2f} hr" if section.hour_angle is not None else "Unknown hr")
    )
    ra_move = section.min_move_ms * axes.x_rate / 1000.0
    dec_move = section.min_move_ms * axes.y_rate / 1000.0
    return [
        f"Equipment Profile = {section.profile}",
        "Dither = both axes, Dither scale = 1.000, Image noise reduction = none, "
        "Guide-frame time lapse = 0, Server disabled",
        f"Pixel scale = {section.plate_scale:.2f} arc-sec/px, Binning = {section.binning}, "
        f"Focal length = {section.focal_length:.0f} mm",
        f"Search region = {section.search_region:.0f} px, Star mass tolerance = disabled",
        f"Camera = {section.camera}, full size = {width} x {height}, no dark, no defect map",
        f"Exposure = {section.exposure_ms:.0f} ms",
        f"Mount = {section.mount}, connected, guiding "
        f"{'enabled' if section.guiding_enabled else 'disabled'}, "
        f"xAngle = {axes.x_angle:.1f}, xRate = {axes.x_rate:.3f}, "
        f"yAngle = {axes.y_angle:.1f}, yRate = {axes.y_rate:.3f}, parity = N/A/N/A",
        f"X guide algorithm = {section.algorithm}, Minimum move = {ra_move:.3f}",
        f"Y guide algorithm = {section.algorithm}, Minimum move = {dec_move:.3f}",
        f"Max RA duration = {section.max_ms[0]:.0f}, Max DEC duration = {section.max_ms[1]:.0f}, "
        f"DEC guide mode = {section.dec_mode}",
        f"{pointing}, Pier side = {section.pier_side.capitalize()}, Rotator pos = N/A, "
        "Alt = Unknown, Az = Unknown",
        f"Lock position = {section.lock[0]:.3f}, {section.lock[1]:.3f}, "
        f"Star position = {section.lock[0]:.3f}, {section.lock[1]:.3f}, HFD = 0.00 px",
        COLUMNS,
    ]


class GuideLogWriter:
    """Writes a PHD2 guide log to ``stream``, flushed after every record.

    Call `open` once, then for each guiding period `begin`, `step` / `drop` /
    `info` for what happens, `end`; and `close` at the end.
    """

    def __init__(self, stream: TextIO):
        self.stream = stream
        self.section: Section | None = None

    def _write(self, *lines: str) -> None:
        self.stream.write("".join(line + "\n" for line in lines))
        self.stream.flush()

    def open(self, when: float) -> None:
        """The version line (PHD2's version, with donutguide's where PHD2 names its OS)."""
        self._write(
            f"PHD2 version {PHD2_VERSION} [donutguide {__version__}], Log version {LOG_VERSION}. "
            f"Log enabled at {local_stamp(when)}"
        )

    def begin(self, section: Section) -> None:
        """A guiding period starts: its header and the column line."""
        if self.section is not None:
            self.end(section.started)
        self.section = section
        self._write("", f"Guiding Begins at {local_stamp(section.started)}", *_header(section))

    def step(self, row: StepRow) -> None:
        """A frame that was measured and trusted (pulsed or not)."""
        self._write(
            f'{row.number},{row.time:.3f},"Mount",{row.dx:.3f},{row.dy:.3f},'
            f"{row.ra_raw:.3f},{row.dec_raw:.3f},{row.ra_guide:.3f},{row.dec_guide:.3f},"
            f"{row.ra_ms:.0f},{row.ra_direction if row.ra_ms > 0 else ''},"
            f"{row.dec_ms:.0f},{row.dec_direction if row.dec_ms > 0 else ''},,,"
            f"{row.mass:.0f},{row.snr:.2f},{row.error}"
        )

    def drop(self, number: int, time: float, status: str, error: int = STAR_LOWSNR) -> None:
        """A frame that was not used, with PHD2's error code and a short status."""
        self._write(
            f'{number},{time:.3f},"DROP",,,,,,,,,,,,,0,0.00,{error},"{short_status(status)}"'
        )

    def info(self, text: str) -> None:
        """An ``INFO:`` line (dither, settling, reference, mount...)."""
        self._write(f"INFO: {' '.join(str(text).split())}")

    def end(self, when: float) -> None:
        """The guiding period ends at ``when``."""
        if self.section is not None:
            self._write(f"Guiding Ends at {local_stamp(when)}")
            self.section = None

    def close(self, when: float) -> None:
        """End any open period and write ``Log closed at``."""
        self.end(when)
        self._write("", f"Log closed at {local_stamp(when)}")


def settling_words(started: bool, status: int = 0, error: str = "") -> str:
    """PHD2's INFO words for settling begun (``started``) or ended with ``status``
    (0: complete; else failed, with ``error``)."""
    if started:
        return "SETTLING STATE CHANGE, Settling started"
    done = "Settling complete" if status == 0 else f"Settling failed: {error}"
    return f"SETTLING STATE CHANGE, {done}"
