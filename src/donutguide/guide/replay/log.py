"""Reading a PHD2 guide log (PHD2's own, or donutguide's) into its guiding sections.

`read_guide_log` returns one `LogSection` a ``Guiding Begins at`` ... ``Guiding Ends``
period: its header facts (pixel scale, exposure, the calibration's rates, Dec,
algorithms and their minimum moves, pulse limits) and per frame the times, raw
distances, guide distances and pulses, as numpy arrays. A frame counts when its
row is a ``"Mount"`` row with an error code of 0 or 1 (as PHD2 Log Viewer counts
them); ``DROP`` rows are only counted. Lock-position moves (``new lock pos`` in
an ``INFO`` line: dithers, a lock set by hand) are kept per frame as the lock's
offset from where the section began, in camera pixels and along the mount axes.

PHD2's conventions hold throughout: distances in pixels along the mount axes
(RA, Dec), positive RA corrected by a West pulse, positive Dec by a South pulse;
a pulse is signed with the distance it corrects; rates in px per second of pulse.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from donutguide.errors import InputError

__all__ = ["GuideLog", "LogSection", "read_guide_log"]

_NUMBER = r"([-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)"
_PATTERNS = {
    "plate_scale": rf"Pixel scale = {_NUMBER}",
    "exposure_ms": rf"Exposure = {_NUMBER} ms",
    "x_rate": rf"xRate = {_NUMBER}",
    "y_rate": rf"yRate = {_NUMBER}",
    "x_angle": rf"xAngle = {_NUMBER}",
    "y_angle": rf"yAngle = {_NUMBER}",
    "declination": rf"(?:^|, |\s)Dec = {_NUMBER} deg",
    "max_ra_ms": rf"Max RA duration = {_NUMBER}",
    "max_dec_ms": rf"Max DEC duration = {_NUMBER}",
}
_LOCK = re.compile(rf"new lock pos = {_NUMBER}, {_NUMBER}")
_START_LOCK = re.compile(rf"^Lock position = {_NUMBER}, {_NUMBER}")
_MIN_MOVE = re.compile(rf"Minimum move = {_NUMBER}")
_AGGRESSION = re.compile(rf"Aggression = {_NUMBER}(%?)")
_HYSTERESIS = re.compile(rf"Hysteresis = {_NUMBER}")
_SIGN = {"W": 1.0, "S": 1.0, "E": -1.0, "N": -1.0}


@dataclass(frozen=True)
class LogSection:
    """One guiding period of a PHD2 guide log.

    Attributes
    ----------
    started : str
        ``Guiding Begins at`` time as written (local time).
    plate_scale : float
        Arcsec per pixel (0 when the header does not say).
    exposure : float
        Exposure, seconds.
    x_rate, y_rate : float
        Calibration rates, px per second of RA and Dec pulse.
    declination : float or None
        Dec of the pointing, degrees.
    ra_algorithm, dec_algorithm : dict
        ``{"name": ..., "min_move": px, "aggression": fraction, "hysteresis": ...}``
        as the header states them (keys present only when stated).
    max_ms : (float, float)
        Longest RA and Dec pulse, ms (inf when not stated).
    time : ndarray
        Seconds since the section began, per frame (when the frame was measured).
    ra_raw, dec_raw : ndarray
        Raw distances of the star from the lock position, px.
    ra_guide, dec_guide : ndarray
        Guide distances the algorithms asked for, px.
    ra_pulse_ms, dec_pulse_ms : ndarray
        Pulses sent after the frame, ms, signed as the distance they correct.
    lock_ra, lock_dec : ndarray
        The lock position's offset from the section's first, along RA and Dec (px).
    settling : ndarray of bool
        Frames measured while settling (after a dither).
    restarted : ndarray of bool
        The first frame after guiding resumed or the lock moved (PHD2 then starts its
        algorithms afresh).
    dithered : ndarray of bool
        The first frame after a dither (PHD2 then moves the whole distance at once).
    dropped : int
        Rows of frames that were not used.
    """

    started: str
    plate_scale: float
    exposure: float
    x_rate: float
    y_rate: float
    declination: float | None
    ra_algorithm: dict
    dec_algorithm: dict
    max_ms: tuple[float, float]
    time: np.ndarray
    ra_raw: np.ndarray
    dec_raw: np.ndarray
    ra_guide: np.ndarray
    dec_guide: np.ndarray
    ra_pulse_ms: np.ndarray
    dec_pulse_ms: np.ndarray
    lock_ra: np.ndarray
    lock_dec: np.ndarray
    settling: np.ndarray
    restarted: np.ndarray
    dithered: np.ndarray
    dropped: int = 0
    header: tuple[str, ...] = ()

    @property
    def frames(self) -> int:
        """Frames used in the section."""
        return int(self.time.size)

    @property
    def ra_pulse_px(self) -> np.ndarray:
        """The RA pulses sent as the distances they move the star (px)."""
        return _moved(self.ra_guide, self.ra_pulse_ms, self.x_rate, self.max_ms[0])

    @property
    def dec_pulse_px(self) -> np.ndarray:
        """The Dec pulses sent as the distances they move the star (px)."""
        return _moved(self.dec_guide, self.dec_pulse_ms, self.y_rate, self.max_ms[1])


def _moved(guide: np.ndarray, pulse_ms: np.ndarray, rate: float, limit: float) -> np.ndarray:
    """The distance each pulse moved the star (px): the guide distance asked, as PHD2's
    performance test takes it (the duration is rounded to whole ms and the rate to 3
    decimals in the log), except where the pulse was cut at the longest one or was sent
    with no guide distance (then its duration times the rate)."""
    timed = pulse_ms * rate / 1000.0
    use_time = (np.abs(pulse_ms) >= limit) | (guide == 0.0)
    return np.where(pulse_ms == 0.0, 0.0, np.where(use_time, timed, guide))


@dataclass(frozen=True)
class GuideLog:
    """A PHD2 guide log: its version line and its guiding sections."""

    path: str
    version: str
    sections: tuple[LogSection, ...] = field(default_factory=tuple)


def _algorithm(line: str) -> dict:
    name = line.split("=", 1)[1].split(",")[0].strip()
    facts: dict = {"name": name}
    for key, pattern in (("min_move", _MIN_MOVE), ("hysteresis", _HYSTERESIS)):
        found = pattern.search(line)
        if found:
            facts[key] = float(found.group(1))
    found = _AGGRESSION.search(line)
    if found:
        facts["aggression"] = float(found.group(1)) / (100.0 if found.group(2) else 1.0)
    facts["fast_switch"] = "FastSwitch = enabled" in line
    return facts


class _Builder:
    """Collects one section's header and rows while the file is read."""

    def __init__(self, started: str):
        self.started = started
        self.header: list[str] = []
        self.facts: dict[str, float] = {}
        self.algorithms = ({"name": "unknown"}, {"name": "unknown"})
        self.rows: list[tuple] = []
        self.lock0: tuple[float, float] | None = None
        self.lock: tuple[float, float] | None = None
        self.settling = False
        self.restart = self.dither = False
        self.dropped = 0

    def header_line(self, line: str) -> None:
        self.header.append(line)
        for key, pattern in _PATTERNS.items():
            found = re.search(pattern, line)
            if found and key not in self.facts:
                self.facts[key] = float(found.group(1))
        if line.startswith("X guide algorithm"):
            self.algorithms = (_algorithm(line), self.algorithms[1])
        elif line.startswith("Y guide algorithm"):
            self.algorithms = (self.algorithms[0], _algorithm(line))
        found = _START_LOCK.search(line)
        if found:
            self.lock0 = self.lock = (float(found.group(1)), float(found.group(2)))

    def info(self, line: str) -> None:
        found = _LOCK.search(line)
        if found:
            self.lock = (float(found.group(1)), float(found.group(2)))
            if self.lock0 is None:
                self.lock0 = self.lock
        if "RESUME" in line or "DITHER" in line or "SET LOCK POSITION" in line:
            self.restart = True
        self.dither = self.dither or "DITHER" in line
        if "Settling started" in line:
            self.settling = True
        elif "Settling complete" in line or "Settling failed" in line:
            self.settling = False

    def row(self, fields: list[str]) -> None:
        if len(fields) < 18 or fields[2].strip('"') != "Mount":
            self.dropped += 1
            return
        try:
            error = int(fields[17] or 0)
            numbers = [float(fields[i] or 0.0) for i in (1, 3, 4, 5, 6, 7, 8, 9, 11)]
        except ValueError:
            self.dropped += 1
            return
        if error not in (0, 1):
            self.dropped += 1
            return
        t, dx, dy, ra, dec, ra_g, dec_g, ra_ms, dec_ms = numbers
        ra_ms *= _SIGN.get(fields[10].strip(), 0.0) if ra_ms else 0.0
        dec_ms *= _SIGN.get(fields[12].strip(), 0.0) if dec_ms else 0.0
        lock = self.lock or (0.0, 0.0)
        lock0 = self.lock0 or (0.0, 0.0)
        moved = (lock[0] - lock0[0], lock[1] - lock0[1])
        flags = (self.settling, self.restart, self.dither)
        self.rows.append((t, dx, dy, ra, dec, ra_g, dec_g, ra_ms, dec_ms, *moved, *flags))
        self.restart = self.dither = False

    def build(self, path: str) -> LogSection | None:
        if not self.rows:
            return None
        a = _dithers_where_seen(np.array(self.rows, dtype=float))
        f = self.facts
        x_rate, y_rate = f.get("x_rate", 0.0), f.get("y_rate", 0.0)
        if not (x_rate > 0 and y_rate > 0):
            msg = (
                f"{path}: the section begun at {self.started} has no calibration rates "
                "(expected 'xRate = ... yRate = ...' in its Mount line)"
            )
            raise InputError(msg)
        lock_ra, lock_dec = _lock_along_axes(a)
        return LogSection(
            started=self.started,
            plate_scale=f.get("plate_scale", 0.0),
            exposure=f.get("exposure_ms", 0.0) / 1000.0,
            x_rate=x_rate,
            y_rate=y_rate,
            declination=f.get("declination"),
            ra_algorithm=self.algorithms[0],
            dec_algorithm=self.algorithms[1],
            max_ms=(f.get("max_ra_ms", np.inf) or np.inf, f.get("max_dec_ms", np.inf) or np.inf),
            time=a[:, 0],
            ra_raw=a[:, 3],
            dec_raw=a[:, 4],
            ra_guide=a[:, 5],
            dec_guide=a[:, 6],
            ra_pulse_ms=a[:, 7],
            dec_pulse_ms=a[:, 8],
            lock_ra=lock_ra,
            lock_dec=lock_dec,
            settling=a[:, 11].astype(bool),
            restarted=a[:, 12].astype(bool),
            dithered=a[:, 13].astype(bool),
            dropped=self.dropped,
            header=tuple(self.header),
        )


def _dithers_where_seen(a: np.ndarray) -> np.ndarray:
    """Each dither's lock move from the frame that shows it on.

    The frame in progress when PHD2 writes a dither's ``INFO`` line may still be measured
    from the old lock; the first one measured from the new lock is the one PHD2 moves the
    whole distance for (its guide distances equal its raw ones). Up to two frames late.
    """
    for i in np.flatnonzero(a[:, 13]):
        later = [
            j
            for j in range(i, min(i + 3, len(a)))
            if np.any(a[j, 3:5]) and np.allclose(a[j, 5:7], a[j, 3:5], atol=1e-3)
        ]
        j = later[0] if later else i
        if j > i:
            a[i:j, 9:11] = a[i - 1, 9:11] if i > 0 else 0.0
            a[j, 12:14], a[i, 13] = 1.0, 0.0
    return a


def _lock_along_axes(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The lock's camera-pixel offsets along RA and Dec, through the linear map from
    the rows' (dx, dy) to their (RA, Dec) raw distances fitted on the section itself."""
    moved = a[:, 9:11]
    if not np.any(moved):
        return np.zeros(len(a)), np.zeros(len(a))
    camera, mount = a[:, 1:3], a[:, 3:5]
    matrix, *_ = np.linalg.lstsq(camera, mount, rcond=None)
    along = moved @ matrix
    return along[:, 0], along[:, 1]


def read_guide_log(path: str | Path) -> GuideLog:
    """Read a PHD2 guide log into its guiding sections.

    Parameters
    ----------
    path : str or Path
        A PHD2 guide log (``PHD2_GuideLog_*.txt``), written by PHD2 or by donutguide;
        it may be gzip-compressed (``.gz``).

    Returns
    -------
    GuideLog
        Its sections with at least one frame, in the order of the file.

    Raises
    ------
    InputError
        When the file cannot be read or holds no guiding section with frames.
    """
    text = _text(Path(path))
    lines = text.splitlines()
    version = lines[0].strip() if lines else ""
    sections: list[LogSection] = []
    builder: _Builder | None = None
    in_rows = False
    for line in lines:
        if line.startswith("Guiding Begins at"):
            _finish(builder, sections, str(path))
            builder, in_rows = _Builder(line.split("at", 1)[1].strip()), False
        elif builder is None:
            continue
        elif line.startswith("Guiding Ends") or line.startswith("Calibration Begins"):
            _finish(builder, sections, str(path))
            builder = None
        elif line.startswith("Frame,Time,mount"):
            in_rows = True
        elif line.startswith("INFO:"):
            builder.info(line)
        elif in_rows and line[:1].isdigit():
            builder.row(line.split(","))
        elif not in_rows:
            builder.header_line(line)
    _finish(builder, sections, str(path))
    if not sections:
        msg = f"{path}: no guiding section with frames (expected 'Guiding Begins at' and rows)"
        raise InputError(msg)
    return GuideLog(str(path), version, tuple(sections))


def _finish(builder: _Builder | None, sections: list[LogSection], path: str) -> None:
    if builder is not None:
        section = builder.build(path)
        if section is not None:
            sections.append(section)


def _text(path: Path) -> str:
    try:
        raw = path.read_bytes()
    except OSError as error:
        msg = f"{path}: cannot be read ({error.strerror or error}); expected a PHD2 guide log"
        raise InputError(msg) from None
    if raw[:2] == b"\x1f\x8b":
        import gzip

        try:
            raw = gzip.decompress(raw)
        except OSError as error:
            msg = f"{path}: a damaged gzip file ({error}); expected a PHD2 guide log"
            raise InputError(msg) from None
    return raw.decode("utf-8", errors="replace")
