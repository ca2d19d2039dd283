"""A mount driven through an INDI server (any INDI telescope driver).

Uses the standard telescope properties: ``CONNECTION``, ``EQUATORIAL_EOD_COORD``
(RA hours, Dec degrees), ``GUIDE_RATE`` (x sidereal), ``TELESCOPE_PIER_SIDE`` where
the driver offers it, and the timed guide pulses ``TELESCOPE_TIMED_GUIDE_NS`` /
``TELESCOPE_TIMED_GUIDE_WE`` (ms). A pulse is sent, and accepted when the driver
marks the property busy (or done); it has ended when the driver marks it done.
The driver refusing it (state Alert) is reported as a pulse not applied; a driver
refusing to connect (state Alert on ``CONNECTION``) is an error at once, with its reason.
"""

from __future__ import annotations

import math

from donutguide.mounts.base import Direction, MountBase, MountError, MountRefused, Pulse
from donutguide.mounts.indi_client import IndiClient

__all__ = ["IndiMount"]

_PULSE = {
    Direction.NORTH: ("TELESCOPE_TIMED_GUIDE_NS", "TIMED_GUIDE_N", "TIMED_GUIDE_S"),
    Direction.SOUTH: ("TELESCOPE_TIMED_GUIDE_NS", "TIMED_GUIDE_S", "TIMED_GUIDE_N"),
    Direction.WEST: ("TELESCOPE_TIMED_GUIDE_WE", "TIMED_GUIDE_W", "TIMED_GUIDE_E"),
    Direction.EAST: ("TELESCOPE_TIMED_GUIDE_WE", "TIMED_GUIDE_E", "TIMED_GUIDE_W"),
}
_PULSE_PROPERTIES = ("TELESCOPE_TIMED_GUIDE_NS", "TELESCOPE_TIMED_GUIDE_WE")
_WORTH_TELLING = ("[WARNING]", "[ERROR]")  # INDI drivers' own prefixes for their messages


class IndiMount(MountBase):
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
        self._heard = 0  # the serial up to which the driver's messages were looked at

    def __repr__(self) -> str:
        return f"IndiMount({self.address!r}, {self.device!r})"

    def __str__(self) -> str:
        return f"INDI device {self.device!r} at {self.address}"

    # -- connection ------------------------------------------------------------------

    def connect(self) -> IndiMount:
        """Connect to the server and the device; check it can take timed guide pulses.

        Raises
        ------
        MountError
            When the server cannot be reached, the device is not on it, its driver
            refuses to connect (e.g. it cannot open its serial port) or it offers no
            timed guide pulses. The connection to the server is closed then.
        """
        self.client.connect()
        self._heard = self.client.serial()  # what the driver says on connecting is news
        try:
            self._connect_device()
        except BaseException:
            self.client.close()
            raise
        return self

    def news(self) -> list[str]:
        """The driver's warnings and errors received since the last call (or connect).

        INDI drivers say what goes wrong in ``message`` elements (``[WARNING] ...``,
        ``[ERROR] ...``), often without refusing anything: a guide log should show them.
        """
        latest = self.client.serial()
        said = self.client.messages_for(self.device, since=self._heard, until=latest)
        self._heard = latest
        return [text for text in said if text.lstrip().upper().startswith(_WORTH_TELLING)]

    def _connect_device(self) -> None:
        try:
            connection = self._get("CONNECTION", f"waiting for device {self.device!r} to appear")
        except MountError as error:
            known = self.client.devices()
            msg = f"{error} (devices on this server: {', '.join(known) or 'none'})"
            raise MountError(msg) from None
        if not (connection.values.get("CONNECT") and connection.state == "Ok"):
            self._connect_driver()
        # Everything the driver defined on connecting is announced once this returns.
        self.client.sync(self.device, "CONNECTION", f"reading the properties of {self.device!r}")
        for name in (*_PULSE_PROPERTIES, "EQUATORIAL_EOD_COORD"):
            try:
                self._get(name, f"waiting for {name}")
            except MountError:
                msg = (
                    f"INDI device {self.device!r} at {self.address} does not offer {name}: "
                    "it cannot be pulse-guided"
                )
                raise MountError(msg) from None

    def _connect_driver(self) -> None:
        """Ask the driver to connect to its hardware; raise at once if it reports failure."""
        before = self.client.serial()
        self.client.send("Switch", self.device, "CONNECTION", {"CONNECT": True})

        def answered():
            vector = self.client.vector(self.device, "CONNECTION")
            if vector is None:
                return None
            if vector.serial > before and vector.state == "Alert":
                return vector
            return vector if vector.state == "Ok" and vector.values.get("CONNECT") else None

        vector = self.client.wait(answered, f"connecting device {self.device!r}")
        if vector.state == "Alert":
            said = [vector.message] if vector.message else []
            said += self.client.messages_for(self.device, since=before)[-3:]
            msg = f"INDI device {self.device!r} at {self.address} failed to connect: " + (
                "; ".join(said) or "its driver reported an error (state Alert), no reason given"
            )
            raise MountError(msg)

    def close(self) -> None:
        """Close the connection to the server (the device stays connected there)."""
        self.client.close()

    # -- the Mount protocol ------------------------------------------------------------

    def pulse_guide(self, direction: Direction, duration_ms: float) -> Pulse:
        """Start a pulse; wait until the driver has taken it (not until it ends)."""
        if not (math.isfinite(duration_ms) and duration_ms > 0):
            msg = f"a guide pulse must last > 0 ms, not {duration_ms!r}"
            raise MountError(msg)
        name, element, other = _PULSE[direction]
        before = self.client.serial()
        self.client.send("Number", self.device, name, {element: duration_ms, other: 0.0})

        def taken():
            vector = self.client.vector(self.device, name)
            return vector if vector is not None and vector.serial > before else None

        what = f"sending a {duration_ms:.0f} ms {direction.name.lower()} pulse"
        vector = self.client.wait(taken, what)
        if vector.state == "Alert":
            why = vector.message or "the driver marked the pulse as failed"
            return Pulse(direction, duration_ms, 0.0, f"refused by the mount: {why}")
        return Pulse(direction, duration_ms, duration_ms)

    def guide_rates(self) -> tuple[float, float]:
        """Guide rates (RA, Dec) as fractions of sidereal, from the driver's GUIDE_RATE.

        Raises
        ------
        MountRefused
            When the driver does not report them (the connection is fine).
        """
        self._alive()
        vector = self.client.vector(self.device, "GUIDE_RATE")  # announced during connect()
        values = {} if vector is None else vector.values
        rates = (values.get("GUIDE_RATE_WE"), values.get("GUIDE_RATE_NS"))
        if all(isinstance(rate, float) and rate > 0 for rate in rates):  # NaN fails too
            return rates
        if vector is None:
            problem = "does not report GUIDE_RATE"
        else:
            problem = (
                f"reports GUIDE_RATE as {dict(values)} "
                "(expected GUIDE_RATE_WE and GUIDE_RATE_NS > 0)"
            )
        msg = (
            f"INDI device {self.device!r} at {self.address} {problem}: give the guide "
            "rates (x sidereal) as mount.guide_rates in observatory.toml"
        )
        raise MountRefused(msg)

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
            msg = f"lost the INDI server at {self.address}: {self.client.lost or 'not connected'}"
            raise MountError(msg)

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
            msg = (
                f"INDI property {name} of {self.device!r} has no element {element} "
                f"(it has {', '.join(vector.values) or 'none'})"
            )
            raise MountError(msg)
        return vector.values[element]
