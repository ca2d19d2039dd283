"""What a guider needs from a mount, whatever drives it."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol

from donutguide.errors import DonutguideError

__all__ = ["SIDEREAL_ARCSEC_PER_S", "Direction", "Mount", "MountError", "MountRefused", "Pulse"]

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


class Mount(Protocol):
    """A mount that can be pulse-guided."""

    def pulse_guide(self, direction: Direction, duration_ms: float) -> Pulse:
        """Start a guide pulse; return what was really applied."""
        ...

    def guide_rates(self) -> tuple[float, float]:
        """Guide rates in RA and Dec, as fractions of the sidereal rate."""
        ...

    def declination(self) -> float:
        """Declination of the pointing, degrees."""
        ...

    def pier_side(self) -> str:
        """``"east"``, ``"west"`` or ``"unknown"``."""
        ...

    def is_pulse_guiding(self) -> bool:
        """Whether a pulse is still running."""
        ...
