"""What the guider keeps of the mount: what it says, whether it reconnected, and the
calibration moved to its pointing (declination, pier side, binning)."""

from __future__ import annotations

from collections.abc import Callable

from donutguide.guide.calibration import Calibration
from donutguide.guide.events import Alert, Event, MountBack, MountLost
from donutguide.mounts.base import Mount, MountError, MountNotice

__all__ = ["MountWatch"]


class MountWatch:
    """Listens to ``mount`` and reads its pointing; ``publish`` carries what it tells.

    Parameters
    ----------
    mount : Mount
    base_calibration : Calibration
        The configured one, moved to each field's pointing by `calibration_for`.
    publish : callable
        Publishes an `Event` (the guider's bus).
    """

    def __init__(
        self, mount: Mount, base_calibration: Calibration, publish: Callable[[Event], None]
    ):
        self.mount, self.base_calibration, self.publish = mount, base_calibration, publish
        self.connections = mount.connections
        self.header_dec: float | None = None  # the last frame's DEC, when the mount is mute
        mount.listen(self.heard)

    def heard(self, notice: MountNotice) -> None:
        """What the mount said: lost, back, or its driver's words."""
        if notice.kind == "lost":
            self.publish(MountLost(notice.message))
        elif notice.kind == "back":
            self.publish(MountBack(notice.message, notice.away))
        else:
            level = "warning" if notice.kind == "said" else "info"
            self.publish(Alert(notice.message, level, "mount"))

    def relay(self) -> None:
        """Pass on what the mount's driver said lately (its warnings and errors)."""
        self.mount.relay()

    def reconnected(self) -> bool:
        """Whether the mount connected again since last asked (maybe restarted, re-pointed)."""
        connections = self.mount.check()
        if connections == self.connections:
            return False
        self.connections = connections
        return True

    @staticmethod
    def reading(read, fallback):
        """``read()`` (a mount's reading), or ``fallback`` when the mount cannot say."""
        try:
            return read()
        except MountError:
            return fallback

    def pier_side(self, header_side: str) -> str:
        """``"east"`` or ``"west"`` from the mount when the header does not say, or ''."""
        if header_side:
            return header_side
        side = self.reading(self.mount.pier_side, "unknown")
        return side if side in ("east", "west") else ""

    def calibration_for(self, key: dict, t: float) -> Calibration:
        """The calibration moved to this field's declination, pier side and binning."""
        side = self.reading(self.mount.pier_side, "unknown")
        if side == "unknown" and key["pier_side"] in ("east", "west"):
            side = key["pier_side"]
        declination = self.reading(self.mount.declination, None)
        if declination is None and self.header_dec is not None:
            declination = self.header_dec
            self.publish(
                Alert(
                    f"the mount does not give its declination: RA pulses sized for the frame "
                    f"header's Dec {declination:+.1f}",
                    "warning",
                    t=t,
                )
            )
        elif declination is None:
            declination = self.base_calibration.declination
            self.publish(
                Alert(
                    f"the mount's declination is unknown: RA pulses sized for Dec "
                    f"{declination:.0f} until it answers",
                    "warning",
                    t=t,
                )
            )
        return self.base_calibration.for_pointing(declination, side, int(key["binning"]))
