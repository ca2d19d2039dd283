"""An ASCOM Alpaca telescope, pulse-guided over HTTP with ``alpyca``.

Every request to the Alpaca server goes through one helper, `AlpacaMount._call`,
which turns network failures into `MountError` messages that say what was being
done, where, and what went wrong. A pulse the mount refuses (parked, slewing,
driver error) is not an error: it comes back as a `Pulse` with ``applied_ms`` 0
and a note saying why.

Pulses are serialised: before a pulse is sent, the mount is asked whether one is
still running and the new one waits for it to end, because many drivers reject
(or silently cut) a second pulse while one runs. An RA and a Dec correction
therefore take the sum of their durations.

The timeout is honoured by giving the ``alpyca`` device a `requests.Session`
that applies it to every request (``alpyca`` 3.x hard-codes 5 s per request and
has no timeout argument). As with any ``requests`` timeout it bounds connecting
and each wait for data, not the total time of a slowly trickling answer.
"""

from __future__ import annotations

import contextlib
import math
import numbers
import threading
import time
import warnings
from collections.abc import Callable
from typing import Any, TypeVar

import requests
from alpaca import exceptions as ascom
from alpaca.telescope import GuideDirections, Telescope

from donutguide.errors import DonutguideWarning, InputError
from donutguide.mounts.base import (
    SIDEREAL_ARCSEC_PER_S,
    Direction,
    MountBase,
    MountError,
    MountRefused,
    Pulse,
)

__all__ = ["AlpacaMount"]

T = TypeVar("T")

_DEG_PER_S_SIDEREAL = SIDEREAL_ARCSEC_PER_S / 3600.0
_POLL_S = 0.05

_GUIDE_DIRECTIONS = {
    Direction.NORTH: GuideDirections.guideNorth,
    Direction.SOUTH: GuideDirections.guideSouth,
    Direction.EAST: GuideDirections.guideEast,
    Direction.WEST: GuideDirections.guideWest,
}
# ASCOM SideOfPier: pierEast (0) is the normal pointing state, pierWest (1) through the pole.
_PIER_SIDES = {0: "east", 1: "west"}

# What a driver raises when it understood the request and said no.
_REFUSALS = (
    ascom.ActionNotImplementedException,
    ascom.DriverException,
    ascom.InvalidOperationException,
    ascom.InvalidValueException,
    ascom.NotImplementedException,
    ascom.OperationCancelledException,
    ascom.ParkedException,
    ascom.SlavedException,
    ascom.ValueNotSetException,
)


class _Refused(MountRefused):
    """The driver answered, but refused the request (an ASCOM error)."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


class _TimeoutSession(requests.Session):
    """A session that applies one timeout to every request, whatever the caller asked."""

    def __init__(self, timeout: float) -> None:
        super().__init__()
        self.timeout = timeout

    def request(self, method: str, url: str, **kwargs: Any) -> requests.Response:
        kwargs["timeout"] = self.timeout
        return super().request(method, url, **kwargs)


def _root_cause(exc: BaseException) -> str:
    """The innermost reason of a network error in plain words (e.g. "Connection refused")."""
    todo, seen = [exc], set()
    while todo:
        error = todo.pop(0)
        if id(error) in seen:
            continue
        seen.add(id(error))
        if isinstance(error, OSError) and error.strerror:
            return error.strerror
        linked = (getattr(error, "reason", None), error.__cause__, error.__context__, *error.args)
        todo.extend(x for x in linked if isinstance(x, BaseException))
    return str(exc)


class AlpacaMount(MountBase):
    """An ASCOM Alpaca telescope, implementing the `Mount` protocol.

    Parameters
    ----------
    address : str
        ``"host:port"`` of the Alpaca server, e.g. ``"127.0.0.1:11111"``.
    device : int
        The telescope's device number on that server.
    timeout : float
        Seconds to wait for the server to accept a connection or answer a request.

    Notes
    -----
    Call `connect` before guiding. `close` releases the HTTP connection but leaves
    the mount connected (and tracking): the guider is usually a guest of the
    observatory software, and on many Alpaca servers ``Connected = False``
    disconnects the hardware for every client.
    """

    def __init__(self, address: str, device: int = 0, *, timeout: float = 10.0) -> None:
        if not (isinstance(timeout, numbers.Real) and math.isfinite(timeout) and timeout > 0):
            msg = f"timeout must be a positive number of seconds, got {timeout!r}"
            raise InputError(msg)
        self.address = address
        self.device = device
        self.timeout = float(timeout)
        self._where = f"Alpaca mount at {address} device {device}"
        self._telescope = Telescope(address, device)
        if isinstance(getattr(self._telescope, "rqs", None), requests.Session):
            self._telescope.rqs.close()
            self._telescope.rqs = _TimeoutSession(self.timeout)
        else:
            warnings.warn(
                f"this alpyca version has no request session to give the {self.timeout:g} s "
                "timeout to; its own per-request timeout applies",
                DonutguideWarning,
                stacklevel=2,
            )
        self._pulse_lock = threading.Lock()
        self._pulse_end = 0.0  # time.monotonic() when the last pulse sent should end

    def __repr__(self) -> str:
        return f"AlpacaMount({self.address!r}, {self.device}, timeout={self.timeout:g})"

    def __str__(self) -> str:
        return self._where

    def __enter__(self) -> AlpacaMount:
        self.connect()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- the one way to talk to the server ------------------------------------------

    def _call(self, what: str, action: Callable[..., T], *args: Any) -> T:
        """Run ``action(*args)`` against the server, turning failures into `MountError`.

        ``what`` says what was being done ("reading Declination") for the message.
        ASCOM refusals raise `_Refused` (a `MountError`) so callers may catch them.
        """
        t = self.timeout
        try:
            return action(*args)
        except ascom.NotConnectedException as exc:
            msg = (
                f"{self._where} says it is not connected, while {what}: {exc}. "
                "Call connect() first, or check the driver's link to the mount."
            )
            raise MountError(msg) from exc
        except _REFUSALS as exc:
            reason = str(exc) or type(exc).__name__
            raise _Refused(f"{self._where} refused {what}: {reason}", reason) from exc
        except requests.ConnectTimeout as exc:
            msg = f"{self._where} could not be reached within {t:g} s while {what}"
            raise MountError(msg) from exc
        except requests.Timeout as exc:
            msg = f"{self._where} did not answer within {t:g} s while {what}"
            raise MountError(msg) from exc
        except requests.ConnectionError as exc:
            msg = (
                f"{self._where} could not be reached while {what}: {_root_cause(exc)}. "
                "Is the Alpaca server running, and is the address right?"
            )
            raise MountError(msg) from exc
        except ascom.AlpacaRequestException as exc:
            msg = (
                f"{self._where} answered with an HTTP error while {what} "
                f"(is the device number right, and is it a telescope?): {exc}"
            )
            raise MountError(msg) from exc
        except (ValueError, KeyError) as exc:
            msg = f"{self._where} sent an answer that is not valid Alpaca while {what}: {exc!r}"
            raise MountError(msg) from exc
        except requests.RequestException as exc:
            msg = f"{self._where}: the request failed while {what}: {_root_cause(exc)}"
            raise MountError(msg) from exc

    def _read(self, name: str) -> Any:
        return self._call(f"reading {name}", getattr, self._telescope, name)

    def _write(self, name: str, value: object) -> None:
        self._call(f"setting {name} to {value}", setattr, self._telescope, name, value)

    # -- session --------------------------------------------------------------------

    def connect(self) -> AlpacaMount:
        """Connect and check that the mount can pulse-guide (it is not moved).

        Raises
        ------
        MountError
            If the server cannot be reached or the mount cannot pulse-guide.
        """
        self._write("Connected", True)
        if not self._read("CanPulseGuide"):
            msg = (
                f"{self._where}{self._name_in_brackets()} cannot pulse-guide "
                "(CanPulseGuide is False): choose a driver or a setting that supports "
                "pulse guiding"
            )
            raise MountError(msg)
        if self._read("AtPark"):
            warnings.warn(
                f"{self._where} is parked: pulses will be refused until it is unparked",
                DonutguideWarning,
                stacklevel=2,
            )
        return self

    def unpark(self) -> None:
        """Unpark the mount (for observatory scripts and tests; the guider never does)."""
        if self._read("AtPark"):
            if not self._read("CanUnpark"):
                msg = f"{self._where} is parked and cannot be unparked remotely: unpark it"
                raise MountError(msg)
            self._call("unparking", self._telescope.Unpark)

    def track(self) -> None:
        """Switch tracking on, when the driver lets it be set."""
        if not self._read("Tracking"):
            if self._read("CanSetTracking"):
                self._write("Tracking", True)
            else:
                msg = (
                    f"{self._where} is not tracking and cannot be told to: guiding will fight drift"
                )
                warnings.warn(msg, DonutguideWarning, stacklevel=2)

    def close(self) -> None:
        """Release the HTTP connection; the mount stays connected. Never raises."""
        with contextlib.suppress(Exception):
            self._telescope.rqs.close()

    def _name_in_brackets(self) -> str:
        try:
            return f" ({self._read('Name')})"
        except MountError:
            return ""

    # -- the Mount protocol ----------------------------------------------------------

    def pulse_guide(self, direction: Direction, duration_ms: float) -> Pulse:
        """Start a guide pulse, after any running one has ended; return what was applied.

        Parameters
        ----------
        direction : Direction
            Direction on the sky.
        duration_ms : float
            Requested duration, milliseconds; sent rounded to a whole millisecond,
            and ``applied_ms`` is that rounded value.

        Returns
        -------
        Pulse
            ``applied_ms`` is 0 with a note when the mount refused the pulse, when it
            rounded to 0 ms, or when an earlier pulse was still running after waiting.

        Raises
        ------
        MountError
            If ``duration_ms`` is not a positive finite number, or the server cannot
            be reached.
        """
        direction = Direction(direction)
        if not (isinstance(duration_ms, numbers.Real) and math.isfinite(duration_ms)):
            msg = f"pulse duration must be a finite number of milliseconds, got {duration_ms!r}"
            raise MountError(msg)
        if duration_ms <= 0:
            msg = f"pulse duration must be positive, got {duration_ms!r} ms"
            raise MountError(msg)
        milliseconds = math.floor(duration_ms + 0.5)
        if milliseconds == 0:
            note = "shorter than 1 ms: Alpaca pulses are whole milliseconds, nothing sent"
            return Pulse(direction, duration_ms, 0.0, note)
        with self._pulse_lock:
            deadline = max(self._pulse_end, time.monotonic()) + self.timeout
            if not self._wait_idle(deadline):
                note = (
                    "not sent: the mount still reported an earlier pulse running "
                    f"{self.timeout:g} s after it should have ended"
                )
                return Pulse(direction, duration_ms, 0.0, note)
            what = f"starting a {milliseconds} ms {direction.name} pulse"
            try:
                self._call(
                    what, self._telescope.PulseGuide, _GUIDE_DIRECTIONS[direction], milliseconds
                )
            except _Refused as exc:
                return Pulse(direction, duration_ms, 0.0, f"refused by the mount: {exc.reason}")
            self._pulse_end = time.monotonic() + milliseconds / 1000.0
        return Pulse(direction, duration_ms, float(milliseconds))

    def guide_rates(self) -> tuple[float, float]:
        """Guide rates in RA and Dec, as fractions of the sidereal rate."""
        ra = self._read("GuideRateRightAscension")
        dec = self._read("GuideRateDeclination")
        return ra / _DEG_PER_S_SIDEREAL, dec / _DEG_PER_S_SIDEREAL

    def declination(self) -> float:
        """Declination of the pointing, degrees."""
        return float(self._read("Declination"))

    def pointing(self) -> tuple[float, float]:
        """Right ascension and declination of the pointing, degrees."""
        return float(self._read("RightAscension")) * 15.0, self.declination()

    def pier_side(self) -> str:
        """``"east"`` (ASCOM pierEast, the normal pointing state), ``"west"`` or ``"unknown"``."""
        try:
            side = self._read("SideOfPier")
        except _Refused:
            return "unknown"
        return _PIER_SIDES.get(int(side), "unknown")

    def is_pulse_guiding(self) -> bool:
        """Whether the mount reports a pulse still running."""
        return bool(self._read("IsPulseGuiding"))

    def wait_pulses(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` seconds for running pulses to end; True if they did."""
        return self._wait_idle(time.monotonic() + timeout_s)

    def _wait_idle(self, deadline: float) -> bool:
        while self.is_pulse_guiding():
            if time.monotonic() >= deadline:
                return False
            time.sleep(_POLL_S)
        return True
