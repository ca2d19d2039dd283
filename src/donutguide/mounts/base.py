"""What a guider needs from a mount, whatever drives it."""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from donutguide.errors import DonutguideError

__all__ = [
    "SIDEREAL_ARCSEC_PER_S",
    "Direction",
    "Mount",
    "MountBase",
    "MountError",
    "MountNotice",
    "MountRefused",
    "Pulse",
]

SIDEREAL_ARCSEC_PER_S = 15.041


class MountError(DonutguideError):
    """The mount could not be reached or refused a command."""


class MountRefused(MountError):
    """The mount answered, and said no (not offered, not allowed now): it is still there."""


class Direction(enum.Enum):
    """Guide pulse directions, as on the sky (the mount handles its own axes)."""

    NORTH = "N"
    SOUTH = "S"
    EAST = "E"
    WEST = "W"

    @property
    def axis(self) -> str:
        """``"ra"`` or ``"dec"``."""
        return "dec" if self in (Direction.NORTH, Direction.SOUTH) else "ra"

    @property
    def sign(self) -> int:
        """+1 for North and West (positive pointing offsets), -1 otherwise."""
        return 1 if self in (Direction.NORTH, Direction.WEST) else -1

    @classmethod
    def of(cls, axis: str, milliseconds: float) -> Direction:
        """The direction that moves ``axis`` by the sign of ``milliseconds``."""
        if axis == "ra":
            return cls.WEST if milliseconds >= 0 else cls.EAST
        return cls.NORTH if milliseconds >= 0 else cls.SOUTH


@dataclass(frozen=True)
class Pulse:
    """A guide pulse as requested and as the mount really applied it.

    ``sent`` is False when nothing reached the mount (dry run, mount away).
    """

    direction: Direction
    requested_ms: float
    applied_ms: float
    note: str = ""
    sent: bool = True


@dataclass(frozen=True)
class MountNotice:
    """What a mount tells the guider besides its readings.

    ``kind`` is ``"said"`` (its driver's warning or error), ``"lost"`` (it stopped
    answering), ``"back"`` (it answers again, after ``away`` s) or ``"info"``.
    """

    message: str
    kind: str = "info"
    away: float = 0.0


class Mount(Protocol):
    """A mount that can be pulse-guided: everything the guider asks of one.

    `MountBase` gives the defaults of every method but the five readings and the pulse.
    """

    connections: int

    def connect(self) -> Mount:
        """Connect (raise `MountError` when it cannot be reached); return the mount."""
        ...

    def close(self) -> None:
        """Release the connection; never raises."""
        ...

    def pulse_guide(self, direction: Direction, duration_ms: float) -> Pulse:
        """Start a guide pulse; return what was really applied."""
        ...

    def guide_rates(self) -> tuple[float, float]:
        """Guide rates in RA and Dec, as fractions of the sidereal rate."""
        ...

    def declination(self) -> float | None:
        """Declination of the pointing, degrees (None: the mount cannot say)."""
        ...

    def pier_side(self) -> str:
        """``"east"``, ``"west"`` or ``"unknown"``."""
        ...

    def is_pulse_guiding(self) -> bool:
        """Whether a pulse is still running."""
        ...

    def wait_pulses(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for running pulses to end; False if one still runs."""
        ...

    def check(self) -> int:
        """Reconnect now if the mount is away and it is time; return `connections`."""
        ...

    def news(self) -> list[str]:
        """The driver's warnings and errors since the last call."""
        ...

    def listen(self, handler: Callable[[MountNotice], None]) -> None:
        """Tell ``handler`` every `MountNotice` from now on (one handler: the last given)."""
        ...

    def relay(self) -> None:
        """Tell the listener what the driver said since the last call (`news`)."""
        ...


class MountBase:
    """The defaults of the `Mount` protocol: a mount that never reconnects, cannot
    wait for its pulses, and whose driver says nothing. Backends derive from it."""

    connections: int = 0  # grows at every (re)connection where the mount reconnects
    _listener: Callable[[MountNotice], None] | None = None

    def connect(self) -> MountBase:
        return self

    def close(self) -> None:
        return None

    def wait_pulses(self, timeout_s: float) -> bool:
        return True

    def check(self) -> int:
        return self.connections

    def news(self) -> list[str]:
        return []

    def listen(self, handler: Callable[[MountNotice], None]) -> None:
        self._listener = handler

    def relay(self) -> None:
        for text in self.news():
            self.notify(MountNotice(f"the mount's driver says: {text}", "said"))

    def notify(self, notice: MountNotice) -> None:
        """Pass ``notice`` to the listener, if there is one."""
        if self._listener is not None:
            self._listener(notice)
