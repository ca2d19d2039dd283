"""A mount driven through an INDI server (any INDI telescope driver).

Uses the standard telescope properties: ``CONNECTION``, ``EQUATORIAL_EOD_COORD``
(RA hours, Dec degrees), ``GUIDE_RATE`` (x sidereal), ``TELESCOPE_PIER_SIDE`` where
the driver offers it, and the timed guide pulses ``TELESCOPE_TIMED_GUIDE_NS`` /
``TELESCOPE_TIMED_GUIDE_WE`` (ms). A pulse is sent, and accepted when the driver
marks the property busy (or done); it has ended when the driver marks it done.
The driver refusing it (state Alert) is reported as a pulse not applied.
"""

from __future__ import annotations

import math

from donutguide.mounts.base import Direction, MountError, Pulse
from donutguide.mounts.indi_client import IndiClient

__all__ = ["IndiMount"]

_PULSE = {
    Direction.NORTH: ("TELESCOPE_TIMED_GUIDE_NS", "TIMED_GUIDE_N", "TIMED_GUIDE_S"),
    Direction.SOUTH: ("TELESCOPE_TIMED_GUIDE_NS", "TIMED_GUIDE_S", "TIMED_GUIDE_N"),
    Direction.WEST: ("TELESCOPE_TIMED_GUIDE_WE", "TIMED_GUIDE_W", "TIMED_GUIDE_E"),
    Direction.EAST: ("TELESCOPE_TIMED_GUIDE_WE", "TIMED_GUIDE_E", "TIMED_GUIDE_W"),
}
_PULSE_PROPERTIES = ("TELESCOPE_TIMED_GUIDE_NS", "TELESCOPE_TIMED_GUIDE_WE")


class IndiMount:
    """A telescope device on an INDI server.

    Parameters
    ----------
    address : str
        ``host:port`` of the server (``unix:/path`` for a local socket file).
    device : str
        The INDI device name, e.g. ``"Telescope Simulator"``, ``"EQMod Mount"``.
    timeout : float
        Seconds to wait for any answer of the server.
    """

    def __init__(
        self,
        address: str = "127.0.0.1:7624",
        device: str = "Telescope Simulator",
        *,
        timeout: float = 10.0,
    ):
        self.address, self.device, self.timeout = address, device, timeout
        self.client = IndiClient(address, timeout=timeout)

    def __repr__(self) -> str:
        return f"IndiMount({self.address!r}, {self.device!r})"

    # -- connection ------------------------------------------------------------------

    def connect(self) -> IndiMount:
        """Connect to the server and the device; check it can take timed guide pulses."""
        self.client.connect()
        try:
            self._get("CONNECTION", f"waiting for device {self.device!r} to appear")
        except MountError as error:
            self.client.close()
            known = self.client.devices()
            raise MountError(
                f"{error} (devices on this server: {', '.join(known) or 'none'})"
            ) from None
        if not self._get("CONNECTION", "").values.get("CONNECT"):
            self.client.send("Switch", self.device, "CONNECTION", {"CONNECT": True})
            self.client.wait(
                lambda: self._is("CONNECTION", "Ok") and self._value("CONNECTION", "CONNECT"),
                f"connecting device {self.device!r}",
            )
        for name in (*_PULSE_PROPERTIES, "EQUATORIAL_EOD_COORD"):
            try:
                self._get(name, f"waiting for {name}")
            except MountError:
                self.client.close()
                raise MountError(
                    f"INDI device {self.device!r} at {self.address} does not offer {name}: "
                    "it cannot be pulse-guided"
                ) from None
        return self

    def close(self) -> None:
        """Close the connection to the server (the device stays connected there)."""
        self.client.close()

    # -- the Mount protocol ------------------------------------------------------------

    def pulse_guide(self, direction: Direction, duration_ms: float) -> Pulse:
        """Start a pulse; wait until the driver has taken it (not until it ends)."""
        if not (math.isfinite(duration_ms) and duration_ms > 0):
            raise MountError(f"a guide pulse must last > 0 ms, not {duration_ms!r}")
        name, element, other = _PULSE[direction]
        before = self.client.serial()
        self.client.send("Number", self.device, name, {element: duration_ms, other: 0.0})
        vector = self.client.wait(
            lambda: (v := self._get(name, "")).serial > before and v,
            f"sending a {duration_ms:.0f} ms {direction.name.lower()} pulse",
        )
        if vector.state == "Alert":
            why = vector.message or "the driver marked the pulse as failed"
            return Pulse(direction, duration_ms, 0.0, f"refused by the mount: {why}")
        return Pulse(direction, duration_ms, duration_ms)

    def guide_rates(self) -> tuple[float, float]:
        vector = self._get("GUIDE_RATE", "reading GUIDE_RATE")
        return float(vector.values["GUIDE_RATE_WE"]), float(vector.values["GUIDE_RATE_NS"])

    def declination(self) -> float:
        return float(self._value("EQUATORIAL_EOD_COORD", "DEC"))

    def pointing(self) -> tuple[float, float]:
        """Right ascension and declination reported by the mount, degrees."""
        values = self._get("EQUATORIAL_EOD_COORD", "reading the pointing").values
        return 15.0 * float(values["RA"]), float(values["DEC"])

    def pier_side(self) -> str:
        vector = self.client.vector(self.device, "TELESCOPE_PIER_SIDE")
        if vector is None:
            return "unknown"
        if vector.values.get("PIER_WEST"):
            return "west"
        return "east" if vector.values.get("PIER_EAST") else "unknown"

    def is_pulse_guiding(self) -> bool:
        self._alive()
        return any(self._is(name, "Busy") for name in _PULSE_PROPERTIES)

    def wait_pulses(self, timeout_s: float) -> bool:
        """Wait until no pulse runs; True if they ended within ``timeout_s``."""
        try:
            self.client.wait(lambda: not self.is_pulse_guiding(), "", timeout=timeout_s)
        except MountError:
            self._alive()
            return False
        return True

    # -- set-up, for tests and observatory scripts ---------------------------------------

    def unpark(self) -> None:
        """Unpark, when the driver has a park switch and is parked."""
        vector = self.client.vector(self.device, "TELESCOPE_PARK")
        if vector is not None and vector.values.get("PARK"):
            self.client.send(
                "Switch", self.device, "TELESCOPE_PARK", {"PARK": False, "UNPARK": True}
            )
            self.client.wait(lambda: not self._value("TELESCOPE_PARK", "PARK"), "unparking")

    def track(self) -> None:
        """Switch sidereal tracking on."""
        vector = self.client.vector(self.device, "TELESCOPE_TRACK_STATE")
        if vector is not None and not vector.values.get("TRACK_ON"):
            self.client.send(
                "Switch",
                self.device,
                "TELESCOPE_TRACK_STATE",
                {"TRACK_ON": True, "TRACK_OFF": False},
            )
            self.client.wait(lambda: self._value("TELESCOPE_TRACK_STATE", "TRACK_ON"), "tracking")

    def goto(self, ra: float, dec: float, timeout_s: float = 120.0) -> None:
        """Slew to (ra, dec) in degrees and track; wait until it is there (within 1')."""
        self.unpark()
        self.track()
        self.client.send(
            "Switch", self.device, "ON_COORD_SET", {"TRACK": True, "SLEW": False, "SYNC": False}
        )
        before = self.client.serial()
        self.client.send(
            "Number", self.device, "EQUATORIAL_EOD_COORD", {"RA": ra / 15.0, "DEC": dec}
        )

        def arrived() -> bool:
            vector = self._get("EQUATORIAL_EOD_COORD", "")
            off_ra = (15.0 * vector.values["RA"] - ra + 180.0) % 360.0 - 180.0
            off_ra *= math.cos(math.radians(dec))
            near = max(abs(off_ra), abs(vector.values["DEC"] - dec)) < 1.0 / 60.0
            return vector.serial > before and vector.state == "Ok" and near

        self.client.wait(arrived, f"slewing to RA {ra:.4f} Dec {dec:+.4f}", timeout=timeout_s)

    # -- helpers -----------------------------------------------------------------------

    def _alive(self) -> None:
        if self.client.lost or not self.client.connected:
            raise MountError(
                f"lost the INDI server at {self.address}: {self.client.lost or 'not connected'}"
            )

    def _get(self, name: str, what: str):
        """The property ``name`` of this device, waiting for it to be announced."""
        return self.client.wait(
            lambda: self.client.vector(self.device, name),
            what or f"reading {name} of {self.device!r}",
        )

    def _is(self, name: str, state: str) -> bool:
        vector = self.client.vector(self.device, name)
        return vector is not None and vector.state == state

    def _value(self, name: str, element: str):
        vector = self._get(name, f"reading {name}")
        if element not in vector.values:
            raise MountError(f"INDI property {name} of {self.device!r} has no element {element}")
        return vector.values[element]
