"""The guider's events as PHD2 event-server messages.

PHD2's event names and fields (``GuideStep``, ``StarLost``, ``SettleDone``...)
as imaging programs read them; each message carries ``Event``, ``Timestamp``,
``Host`` and ``Inst``. One science frame gives one ``GuideStep``: distances are
from the lock position (which a dither moves), in px.
"""

from __future__ import annotations

import math
import socket

from donutguide.guide import events as ev
from donutguide.guide.remote import PHD2_STATES

__all__ = ["Phd2Events", "app_state"]


_GUIDING = ("Guiding", "LostLock")
_DIRECTIONS = {"W": "West", "E": "East", "N": "North", "S": "South"}
_AVERAGE = 0.3  # weight of the newest frame in AvgDist, PHD2's smoothing of the distance


def app_state(state: str) -> str:
    """The PHD2 application state for a guider state (unknown ones read as Looping)."""
    return PHD2_STATES.get(state, "Looping")


def _quality(star: ev.GuideStar | None) -> dict:
    """StarMass, SNR and HFD as PHD2 rounds them (0 each for no star found)."""
    if star is None:
        return {"StarMass": 0, "SNR": 0.0, "HFD": 0.0}
    return {"StarMass": round(star.mass), "SNR": round(star.snr, 2), "HFD": round(star.hfd, 2)}


class Phd2Events:
    """Turns the guider's events into PHD2 messages (dicts), remembering what it must.

    Parameters
    ----------
    instance : int
        PHD2's instance number (the port is 4400 + instance − 1).
    mount : str
        The mount's name, as ``GuideStep`` gives it.
    """

    def __init__(self, instance: int = 1, mount: str = "Mount"):
        self.host = socket.gethostname()
        self.instance = instance
        self.mount = mount
        self.offset = (0.0, 0.0)
        self.lock = (0.0, 0.0)
        self.avg_dist = 0.0
        self.started: float | None = None
        self.state = "Stopped"
        self.lost_frame = -1  # the frame a StarLost was told for

    def message(self, name: str, timestamp: float, **fields) -> dict:
        """One PHD2 event: ``Event``, ``Timestamp``, ``Host``, ``Inst`` and ``fields``."""
        head = {"Event": name, "Timestamp": round(timestamp, 3), "Host": self.host}
        return {**head, "Inst": self.instance, **fields}

    def translate(self, event: ev.Event) -> list[dict]:
        """The PHD2 messages for one event (none for events PHD2 has no word for)."""
        handler = {
            ev.FrameMeasured: self._measured,
            ev.FrameRefused: self._refused,
            ev.StateChanged: self._state,
            ev.ReferenceChanged: self._reference,
            ev.Dithered: self._dithered,
            ev.LockPositionSet: self._lock_moved,
            ev.StarLost: self._star_lost,
            ev.SettleBegin: self._settle_begin,
            ev.Settling: self._settling,
            ev.SettleDone: self._settle_done,
            ev.Alert: self._alert,
            ev.MountLost: self._mount_lost,
            ev.MountBack: self._mount_back,
        }.get(type(event))
        return handler(event) if handler is not None else []

    def _time(self, event: ev.FrameMeasured | ev.FrameRefused | ev.StarLost) -> float:
        if self.started is None:
            self.started = event.t_start
        return round(event.t_start - self.started, 3)

    def _measured(self, event: ev.FrameMeasured) -> list[dict]:
        m = self.message
        if self.state in ("Paused", "Stopped"):
            return []  # PHD2 sends no guide steps while paused, nor frames when stopped
        if self.state not in _GUIDING:
            star = _quality(event.star) if event.star is not None else {}
            return [m("LoopingExposures", event.wall, Frame=event.number, **star)]
        dx, dy = event.dx, event.dy  # from the lock in effect, as the guider had it
        distance = math.hypot(dx, dy)
        self.avg_dist += _AVERAGE * (distance - self.avg_dist)
        axes = {c.axis: c for c in event.corrections}
        fields = {
            "Frame": event.number,
            "Time": self._time(event),
            "Mount": self.mount,
            "dx": round(dx, 3),
            "dy": round(dy, 3),
            "RADistanceRaw": round(event.ra_px, 3),
            "DECDistanceRaw": round(event.dec_px, 3),
            "RADistanceGuide": round(axes["ra"].guide_px if "ra" in axes else 0.0, 3),
            "DECDistanceGuide": round(axes["dec"].guide_px if "dec" in axes else 0.0, 3),
        }
        for axis, prefix in (("ra", "RA"), ("dec", "DEC")):
            correction = axes.get(axis)
            if correction is not None and correction.direction:
                fields[f"{prefix}Duration"] = round(correction.sent_ms)
                fields[f"{prefix}Direction"] = _DIRECTIONS[correction.direction]
        fields.update(_quality(event.star), AvgDist=round(self.avg_dist, 2))
        return [m("GuideStep", event.wall, **fields)]

    def _refused(self, event: ev.FrameRefused) -> list[dict]:
        if event.number == self.lost_frame:
            return []  # its StarLost was told as the guider found the stars gone
        return [self._lost(event.wall, event.number, self._time(event), event.star, event.reason)]

    def _star_lost(self, event: ev.StarLost) -> list[dict]:
        """The reference's stars are gone: PHD2's ``StarLost`` (its ``Alert`` follows, from
        the guider's own)."""
        self.lost_frame = event.number
        at = self._time(event) if event.t_start is not None else 0.0
        return [self._lost(event.wall, event.number, at, event.star, event.message)]

    def _lost(self, wall: float, number: int, at: float, star, status: str) -> dict:
        """PHD2's ``StarLost``: Frame, Time, StarMass, SNR, HFD, AvgDist, ErrorCode, Status."""
        return self.message(
            "StarLost",
            wall,
            Frame=number,
            Time=at,
            **_quality(star),
            AvgDist=round(self.avg_dist, 2),
            ErrorCode=1,
            Status=status,
        )

    def _state(self, event: ev.StateChanged) -> list[dict]:
        state, before = app_state(event.state), self.state
        self.state = state
        out = []
        if state == before:
            return out
        if state == "Paused":
            out.append(self.message("Paused", event.wall))
        elif before == "Paused":
            out.append(self.message("Resumed", event.wall))
        if state == "Guiding" and before not in (*_GUIDING, "Paused"):
            self.started = None
            out.append(self.message("StartGuiding", event.wall))
        elif state in ("Stopped", "Looping") and before in (*_GUIDING, "Paused"):
            out.append(self.message("GuidingStopped", event.wall))
        elif state == "Stopped" and before == "Looping":
            out.append(self.message("LoopingExposuresStopped", event.wall))
        return [*out, self.message("AppState", event.wall, State=state)]

    def _lock_set(self, wall: float) -> dict:
        x, y = self.lock[0] + self.offset[0], self.lock[1] + self.offset[1]
        return self.message("LockPositionSet", wall, X=round(x, 3), Y=round(y, 3))

    def _reference(self, event: ev.ReferenceChanged) -> list[dict]:
        self.lock, self.offset = event.lock, (0.0, 0.0)
        x, y = event.lock
        star = self.message("StarSelected", event.wall, X=round(x, 3), Y=round(y, 3))
        return [star, self._lock_set(event.wall)]

    def _dithered(self, event: ev.Dithered) -> list[dict]:
        moved = (event.dx - self.offset[0], event.dy - self.offset[1])
        self.offset = (event.dx, event.dy)
        dithered = self.message(
            "GuidingDithered", event.wall, dx=round(moved[0], 3), dy=round(moved[1], 3)
        )
        return [dithered, self._lock_set(event.wall)]

    def _lock_moved(self, event: ev.LockPositionSet) -> list[dict]:
        self.offset = (event.dx, event.dy)
        return [self._lock_set(event.wall)]

    def _settle_begin(self, event: ev.SettleBegin) -> list[dict]:
        return [self.message("SettleBegin", event.wall)]

    def _settling(self, event: ev.Settling) -> list[dict]:
        distance = event.distance if math.isfinite(event.distance) else 0.0
        fields = {
            "Distance": round(distance, 2),
            "Time": round(event.time, 1),
            "SettleTime": round(event.settle_time, 1),
            "StarLocked": event.star_locked,
        }
        return [self.message("Settling", event.wall, **fields)]

    def _settle_done(self, event: ev.SettleDone) -> list[dict]:
        fields = {"Status": event.status}
        if event.status != 0:
            fields["Error"] = event.error
        fields |= {"TotalFrames": event.total_frames, "DroppedFrames": event.dropped_frames}
        return [self.message("SettleDone", event.wall, **fields)]

    def _alert(self, event: ev.Alert) -> list[dict]:
        return [self.message("Alert", event.wall, Msg=event.message, Type=event.level)]

    def _mount_lost(self, event: ev.MountLost) -> list[dict]:
        return [self.message("Alert", event.wall, Msg=event.message, Type="error")]

    def _mount_back(self, event: ev.MountBack) -> list[dict]:
        return [self.message("Alert", event.wall, Msg=event.message, Type="info")]
