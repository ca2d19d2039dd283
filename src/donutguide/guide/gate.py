"""The one gate every pulse passes before the mount, whatever asked for it.

The control's corrections, dithers, calibration steps and remote requests all reach
the mount through a `Gate`. It sends a pulse only when it is a finite number of
milliseconds, no longer than the mount's maximum per pulse, on an axis and in a
direction the Dec guide mode allows, and while guide output is enabled. As in PHD2
(which applies its Dec guide mode to the guide algorithm's moves only), a dither's Dec
move goes out in either direction under ``north`` or ``south`` (its rows say so);
``off`` stops every Dec pulse. A move
longer than the maximum (a dither, a calibration step) is split into pulses sent
one after the other, each waited for; a move that would need more than
`GateLimits.max_pieces` of them is refused. A refusal raises `Refused`, naming the
limit: a request is never clipped into something else. Each pulse becomes a
`Correction` naming its ``source``; moves not tied to a frame are told to ``tell``
(the guider publishes them as `PulsesSent`, which the log writes).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from donutguide.errors import InputError
from donutguide.guide.events import Correction
from donutguide.mounts.base import Direction, Mount, Pulse
from donutguide.settings import DEC_GUIDING

__all__ = ["AXES", "Gate", "GateLimits", "Refused"]

AXES = ("ra", "dec")
_ONE_WAY_LIFTED = ("dither",)  # sources a north or south Dec guide mode does not hold
_PULSE_GRACE_S = 30.0  # s a split move's pulse may outlast its length before it is given up


class Refused(InputError):
    """A pulse or a move the gate will not send; the message names the limit."""


@dataclass(frozen=True)
class GateLimits:
    """What the gate lets through.

    Parameters
    ----------
    max_pulse_ms : float
        The longest pulse the mount is sent.
    dec_guiding : str
        ``"both"``, ``"north"``, ``"south"`` or ``"off"``: the Dec pulses allowed.
    max_pieces : int
        The most pulses one move may be split into on an axis.
    enabled : bool
        Guide output: False sends nothing (the rows say so).
    """

    max_pulse_ms: float = 3000.0
    dec_guiding: str = "both"
    max_pieces: int = 8
    enabled: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_pulse_ms) and self.max_pulse_ms > 0):
            msg = f"max_pulse_ms must be positive and finite, got {self.max_pulse_ms!r}"
            raise InputError(msg)
        if self.dec_guiding not in DEC_GUIDING:
            msg = f"dec_guiding must be one of {', '.join(DEC_GUIDING)}, got {self.dec_guiding!r}"
            raise InputError(msg)

    def allows(self, axis: str, milliseconds: float, source: str = "") -> bool:
        """Whether a pulse of ``milliseconds`` (signed: + West / + North) may go on ``axis``
        for ``source`` (a dither's Dec moves either way under ``north`` or ``south``)."""
        if axis == "ra" or self.dec_guiding == "both":
            return True
        if self.dec_guiding != "off" and source in _ONE_WAY_LIFTED:
            return True
        return {"north": milliseconds > 0, "south": milliseconds < 0}.get(self.dec_guiding, False)

    def lifted(self, axis: str, milliseconds: float, source: str) -> str:
        """The row's note where ``source`` passes the Dec guide mode ('' where it does not)."""
        if self.allows(axis, milliseconds) or not self.allows(axis, milliseconds, source):
            return ""
        return f"Dec guiding {self.dec_guiding} lifted for a {source}, as PHD2"


class Gate:
    """Sends pulses to ``mount`` within ``limits()`` (read at every pulse).

    Parameters
    ----------
    mount : Mount
    limits : callable
        The `GateLimits` in force now.
    tell : callable or None
        Told ``(source, corrections)`` of every `move` (pulses not tied to a frame).
    """

    def __init__(
        self,
        mount: Mount,
        limits: Callable[[], GateLimits],
        tell: Callable[[str, tuple[Correction, ...]], None] | None = None,
    ):
        self.mount, self.limits, self.tell = mount, limits, tell

    def check(self, axis: str, milliseconds: float, limits: GateLimits, source: str = "") -> None:
        """Raise `Refused` unless one pulse of ``milliseconds`` may go on ``axis``."""
        what = f"{source} {axis}".strip()
        if axis not in AXES:
            msg = f"a pulse must be on ra or dec, got {axis!r}"
            raise Refused(msg)
        if isinstance(milliseconds, bool) or not isinstance(milliseconds, (int, float)):
            msg = f"a {axis} pulse must be a number of ms, got {milliseconds!r}"
            raise Refused(msg)
        if not math.isfinite(milliseconds):
            msg = f"refused a {what} pulse of {milliseconds} ms: not a finite number"
            raise Refused(msg)
        if abs(milliseconds) > limits.max_pulse_ms:
            msg = (
                f"refused a {what} pulse of {milliseconds:+.0f} ms: longer than the mount's "
                f"maximum, control.max_pulse_ms = {limits.max_pulse_ms:.0f} ms"
            )
            raise Refused(msg)
        if not limits.allows(axis, milliseconds, source):
            mode = limits.dec_guiding
            msg = f"refused a {what} pulse of {milliseconds:+.0f} ms: Dec guiding {mode}"
            raise Refused(msg)

    def pulse(self, axis: str, milliseconds: float, *, source: str) -> Pulse | None:
        """Send one pulse (signed ms) on ``axis`` for ``source``; None when none goes out
        (output disabled, or 0 ms)."""
        limits = self.limits()
        self.check(axis, milliseconds, limits, source)
        if not limits.enabled or milliseconds == 0.0:
            return None
        return self.mount.pulse_guide(Direction.of(axis, milliseconds), abs(milliseconds))

    def move(
        self, milliseconds: tuple[float, float], *, source: str, note: str = ""
    ) -> tuple[Correction, ...]:
        """Move by (RA, Dec) signed ms, split into pulses within the maximum.

        Both axes' pieces go out together; each round is waited for before the next.
        Everything is checked before the first pulse goes: a refused move sends nothing.
        """
        limits = self.limits()
        plans = [_pieces(axis, ms, limits) for axis, ms in zip(AXES, milliseconds, strict=True)]
        for axis, pieces in zip(AXES, plans, strict=True):
            for piece in pieces:
                self.check(axis, piece, limits, source)
        corrections: list[Correction] = []
        rounds = max(len(p) for p in plans)
        for k in range(rounds):
            longest = 0.0
            for axis, pieces in zip(AXES, plans, strict=True):
                if k < len(pieces):
                    sent = self.pulse(axis, pieces[k], source=source)
                    corrections.append(_row(axis, pieces[k], sent, source, note, limits))
                    longest = max(longest, sent.applied_ms if sent else 0.0)
            if k + 1 < rounds and longest > 0:
                self.mount.wait_pulses(longest / 1000.0 + _PULSE_GRACE_S)
        if self.tell is not None and corrections:
            self.tell(source, tuple(corrections))
        return tuple(corrections)


def _pieces(axis: str, milliseconds: float, limits: GateLimits) -> list[float]:
    """``milliseconds`` as equal pulses no longer than the maximum ([] for none)."""
    if not math.isfinite(milliseconds):
        msg = f"refused a {axis} move of {milliseconds} ms: not a finite number"
        raise Refused(msg)
    if abs(milliseconds) < 1.0:
        return []
    count = math.ceil(abs(milliseconds) / limits.max_pulse_ms)
    if count > limits.max_pieces:
        msg = (
            f"refused a {axis} move of {milliseconds:+.0f} ms: more than "
            f"{limits.max_pieces} pulses of the mount's maximum, control.max_pulse_ms = "
            f"{limits.max_pulse_ms:.0f} ms"
        )
        raise Refused(msg)
    return [milliseconds / count] * count


def _row(
    axis: str, milliseconds: float, pulse: Pulse | None, source: str, note: str, limits: GateLimits
) -> Correction:
    """The log's row of one pulse of a move."""
    held = "" if limits.enabled else "guide output disabled"
    lifted = limits.lifted(axis, milliseconds, source)
    return Correction(
        axis=axis,
        mode=source,
        requested_ms=milliseconds,
        sent_ms=abs(milliseconds) if pulse is not None and pulse.sent else 0.0,
        applied_ms=pulse.applied_ms if pulse else 0.0,
        direction=pulse.direction.value if pulse else "",
        note="; ".join(n for n in (note, lifted, held, pulse.note if pulse else "") if n),
        source=source,
    )
