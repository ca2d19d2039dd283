"""What the monitor knows of the night, kept as plain JSON-ready records.

Built from the guider's events, as they come (a live run) or re-made from a
run's log (`replay`). The web server's threads read it while one thread
applies events; a condition guards it, and every change bumps ``version`` and
wakes the readers waiting in `MonitorState.wait`.

Readers are served from snapshots: each frame's record is made into JSON once,
when it comes (`frames_json` joins the records asked for), and the status once
per version (`status_json`), so that browsers polling the whole night cost the
guider's machine a join of bytes, not a night of records made into JSON again.
"""

from __future__ import annotations

import collections
import json
import math
import re
import threading

import numpy as np

from donutguide.guide.events import (
    Alert,
    Correction,
    Dithered,
    Event,
    FrameMeasured,
    FrameRefused,
    MountBack,
    MountLost,
    ReferenceChanged,
    SettleBegin,
    SettleDone,
    Settling,
    StateChanged,
)
from donutguide.guide.rms import counted, guide_rms

__all__ = ["MonitorState", "state_label"]

RECENT_FRAMES = 50
_MESSAGES = 30


def _number(value) -> float | None:
    """A finite float for JSON, or None (JSON has no NaN)."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def state_label(state: str) -> str:
    """The guider's state as the page shows it: ``"lost-lock"`` → ``"LostLock"``."""
    parts = [part for part in re.split(r"[-_ ]+", state.strip()) if part]
    return "".join(part[:1].upper() + part[1:] for part in parts) or "Unknown"


def _snr(shift) -> float | None:
    """PHD2's SNR of a frame: its correlation peak's significance, the lower axis's."""
    if shift is None:
        return None
    return _number(np.fmin(shift.significance_x, shift.significance_y))


def _applied(correction: Correction) -> float:
    """What the mount really did on one axis, signed (+ West / + North)."""
    sign = {"W": 1.0, "N": 1.0, "E": -1.0, "S": -1.0}.get(correction.direction, 0.0)
    return sign * correction.applied_ms


def _rms(records: list[dict]) -> dict:
    """PHD2's RMS (`donutguide.guide.rms`) of the frames guided on: RA, Dec and their
    total along the mount's axes, and x, y (from the lock in effect) and theirs (px)."""
    used = [r for r in records if counted(r["used"], r["settling"]) and r["x"] is not None]
    mount = guide_rms((r["ra"], r["dec"]) for r in used)
    frame = guide_rms((r["dx"], r["dy"]) for r in used)
    return {
        "count": len(used),
        "ra": mount["first"],
        "dec": mount["second"],
        "total": mount["total"],
        "x": frame["first"],
        "y": frame["second"],
        "total_xy": frame["total"],
    }


class MonitorState:
    """The frames, state, messages and reference of one run, for the web page.

    Parameters
    ----------
    mode : str
        ``"live"`` (a guider's events) or ``"replay"`` (a finished run's log).
    title : str
        What the page calls the run (a folder, a log file).
    plate_scale : float or None
        Arcseconds per pixel, when known (the page then offers arcseconds).
    """

    def __init__(self, *, mode: str = "live", title: str = "", plate_scale: float | None = None):
        self.mode, self.title, self.plate_scale = mode, title, _number(plate_scale)
        self.version = 0
        self.dropped = 0
        self._changed = threading.Condition()
        self._frames: list[dict] = []
        self._frames_json: list[bytes] = []  # each record as JSON, made once
        self._messages: collections.deque[dict] = collections.deque(maxlen=_MESSAGES)
        self._state, self._mount = "waiting", "unknown"
        self._reference: dict | None = None
        self._preview: np.ndarray | None = None
        self._preview_frame = 0
        self._settling = self._dithered = False
        self._status: tuple[int, dict] | None = None
        self._status_json: tuple[int, bytes] | None = None

    # -- writing (one thread: the event pump, or the replay) --------------------------------

    def apply(self, event: Event) -> None:
        """Take in one event of the guider (an unknown kind is ignored)."""
        handler = _HANDLERS.get(type(event))
        if handler is None:
            return
        with self._changed:
            handler(self, event)
            self.version += 1
            self._changed.notify_all()

    def note(self, message: str, level: str = "info", wall: float | None = None) -> None:
        """Add a message of the monitor's own (a lost event, an error showing one)."""
        with self._changed:
            self._message(wall, message, level)
            self.version += 1
            self._changed.notify_all()

    def _message(self, wall: float | None, text: str, level: str = "info") -> None:
        self._messages.append({"wall": _number(wall), "level": level, "text": text})

    def _frame(self, event: FrameMeasured | FrameRefused, record: dict) -> None:
        shift = event.shift
        record.update(
            i=len(self._frames) + 1,
            n=event.number,
            row=event.row,
            t=_number(event.t_start),
            wall=_number(event.wall),
            file=event.file,
            state=event.state,
            x=_number(shift.x) if shift is not None else None,
            y=_number(shift.y) if shift is not None else None,
            sigma_x=_number(shift.sigma_x) if shift is not None else None,
            sigma_y=_number(shift.sigma_y) if shift is not None else None,
            rotation=_number(shift.rotation) if shift is not None else None,
            scale=_number(shift.scale) if shift is not None else None,
            snr=_snr(shift),
            mass=_number(shift.flux_ratio) if shift is not None else None,
            settling=self._settling,
            dither=self._dithered,
        )
        self._dithered = False
        self._state = event.state or self._state
        self._frames.append(record)
        self._frames_json.append(_json(record))
        if event.preview is not None:
            self._preview, self._preview_frame = event.preview, record["i"]

    def _measured(self, event: FrameMeasured) -> None:
        axes = {c.axis: c for c in event.corrections}
        record = {"refused": False, "used": bool(event.used), "reason": event.reason}
        record.update(ra=_number(event.ra_px), dec=_number(event.dec_px))
        record.update(dx=_number(event.dx), dy=_number(event.dy))
        for axis in ("ra", "dec"):
            correction = axes.get(axis)
            record[f"{axis}_ms"] = _applied(correction) if correction else 0.0
            record[f"{axis}_requested_ms"] = correction.requested_ms if correction else 0.0
        self._frame(event, record)
        if self._mount == "unknown" and any(c.applied_ms > 0 for c in event.corrections):
            self._mount = "connected"

    def _refused(self, event: FrameRefused) -> None:
        record = {"refused": True, "used": False, "reason": event.reason, "ra": None, "dec": None}
        record.update(dx=None, dy=None)
        record.update(ra_ms=0.0, dec_ms=0.0, ra_requested_ms=0.0, dec_requested_ms=0.0)
        self._frame(event, record)
        message = getattr(event, "message", "")  # a frame skipped by an error says why
        if message:
            self._message(event.wall, message, "warning")

    def _state_changed(self, event: StateChanged) -> None:
        self._state = event.state
        text = f"{state_label(event.state)}" + (f": {event.message}" if event.message else "")
        self._message(event.wall, text)

    def _reference_changed(self, event: ReferenceChanged) -> None:
        self._reference = {
            "file": event.file,
            "source": event.source,
            "field": event.field,
            "shape": [int(n) for n in event.shape],
            "stars": [[_number(x), _number(y)] for x, y in event.stars],
            "lock": [_number(v) for v in event.lock],
        }
        self._message(event.wall, f"new reference from {event.source}: {event.file}")

    def _dither(self, event: Dithered) -> None:
        self._dithered = True
        text = f"dithered to ({event.dx:+.2f}, {event.dy:+.2f}) px from the lock position"
        self._message(event.wall, text + (" (RA only)" if event.ra_only else ""))

    def _settle_begin(self, event: SettleBegin) -> None:
        self._settling = True
        text = f"settling: within {event.pixels:g} px for {event.time:g} s"
        self._message(event.wall, f"{text} (timeout {event.timeout:g} s)")

    def _settling_frame(self, event: Settling) -> None:
        self._settling = True

    def _settle_done(self, event: SettleDone) -> None:
        self._settling = False
        failed = f"settling failed: {event.error}" if event.error else "settling failed"
        text, level = ("settled", "info") if event.status == 0 else (failed, "warning")
        self._message(event.wall, text, level)

    def _mount_lost(self, event: MountLost) -> None:
        self._mount = "lost"
        self._message(event.wall, f"mount lost: {event.message}", "warning")

    def _mount_back(self, event: MountBack) -> None:
        self._mount = "reconnected"
        self._message(event.wall, f"mount back after {event.away:.0f} s: {event.message}")

    def _alert(self, event: Alert) -> None:
        self._message(event.wall, event.message, event.level)

    # -- reading (any thread) ---------------------------------------------------------------

    def wait(self, version: int | None, timeout: float) -> int:
        """Wait up to ``timeout`` s for a version other than ``version``; return the current."""
        with self._changed:
            if self.version == version:
                self._changed.wait(timeout)
            return self.version

    def frames_since(self, since: int = 0) -> list[dict]:
        """The frame records after the ``since``-th (records count from 1: key ``i``)."""
        with self._changed:
            return self._frames[max(since, 0) :]

    def frames_json(self, since: int = 0) -> tuple[bytes, int]:
        """`frames_since` as a JSON array (made of the records' snapshots), and the
        number (``i``) of the last record in it (``since`` when there is none)."""
        with self._changed:
            chunks = self._frames_json[max(since, 0) :]
            last = len(self._frames_json) if chunks else since
        return b"[" + b",".join(chunks) + b"]", last

    def status_json(self) -> bytes:
        """`status` as JSON, made once per version."""
        with self._changed:
            version = self.version
            if self._status_json is not None and self._status_json[0] == version:
                return self._status_json[1]
            body = _json(self.status())
            self._status_json = (version, body)
            return body

    def preview(self) -> tuple[int, np.ndarray | None]:
        """The latest frame's small image and the record number (``i``) it belongs to."""
        with self._changed:
            return self._preview_frame, self._preview

    def status(self) -> dict:
        """State, counts, RMS (all and the last `RECENT_FRAMES`), reference and messages."""
        with self._changed:
            if self._status is not None and self._status[0] == self.version:
                return self._status[1]
            frames = self._frames
            status = {
                "mode": self.mode,
                "title": self.title,
                "version": self.version,
                "state": self._state,
                "state_label": state_label(self._state),
                "mount": self._mount,
                "frames": sum(1 for r in frames if not r["refused"]),
                "refused": sum(1 for r in frames if r["refused"]),
                "last": len(frames),
                "settling": self._settling,
                "plate_scale": self.plate_scale,
                "rms": {"all": _rms(frames), "recent": _rms(frames[-RECENT_FRAMES:])},
                "reference": self._reference,
                "preview": self._preview_frame,
                "messages": list(self._messages),
                "dropped": self.dropped,
            }
            self._status = (self.version, status)
            return status


def _json(value) -> bytes:
    return json.dumps(value, allow_nan=False, separators=(",", ":")).encode()


_HANDLERS = {
    FrameMeasured: MonitorState._measured,
    FrameRefused: MonitorState._refused,
    StateChanged: MonitorState._state_changed,
    ReferenceChanged: MonitorState._reference_changed,
    Dithered: MonitorState._dither,
    SettleBegin: MonitorState._settle_begin,
    Settling: MonitorState._settling_frame,
    SettleDone: MonitorState._settle_done,
    MountLost: MonitorState._mount_lost,
    MountBack: MonitorState._mount_back,
    Alert: MonitorState._alert,
}
