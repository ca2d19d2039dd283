"""A small client of the INDI XML protocol (version 1.7), enough to drive a mount.

The server sends a stream of XML elements without a root: property definitions
(``defNumberVector`` ...), updates (``setNumberVector`` ...), ``delProperty`` and
``message``. A reader thread parses them as they come and keeps the latest state
of every property; callers wait on a condition for the change they expect. The
client never sends anything but ``getProperties`` and ``new*Vector`` elements,
built with an XML library (names and values are escaped, never formatted in).

Addresses are ``host:port`` (TCP) or ``unix:/path/to/socket`` (a local socket
file, for a server that must not listen on the network).
"""

from __future__ import annotations

import re
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from xml.etree import ElementTree

from donutguide.mounts.base import MountError

__all__ = ["IndiClient", "Vector", "parse_address"]

_KINDS = ("Number", "Switch", "Text", "Light")
_VECTOR = re.compile(r"^(def|set)(Number|Switch|Text|Light|BLOB)Vector$")


def parse_address(address: str) -> tuple[int, object]:
    """``(socket family, socket address)`` for ``host:port`` or ``unix:/path``."""
    if address.startswith("unix:"):
        path = address[len("unix:") :]
        if not path:
            raise MountError(f"INDI address {address!r} names no socket file")
        return socket.AF_UNIX, path
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise MountError(f"INDI address {address!r} is not host:port (e.g. 127.0.0.1:7624)")
    return socket.AF_INET, (host.strip("[]"), int(port))


def _number(text: str) -> float:
    """An INDI number: decimal, or sexagesimal ``d:m:s`` / ``d m s``."""
    text = text.strip()
    try:
        return float(text)
    except ValueError:
        parts = re.split(r"[:\s]+", text)
        sign = -1.0 if parts[0].startswith("-") else 1.0
        value = sum(abs(float(p)) / 60.0**k for k, p in enumerate(parts))
        return sign * value


@dataclass
class Vector:
    """The latest known state of one property."""

    device: str
    name: str
    kind: str
    state: str = "Idle"
    values: dict = field(default_factory=dict)
    serial: int = 0
    message: str = ""


class IndiClient:
    """One connection to an INDI server, with the properties it has announced.

    Parameters
    ----------
    address : str
        ``host:port`` or ``unix:/path``.
    timeout : float
        Seconds to wait for the connection, and the default for `wait`.
    """

    def __init__(self, address: str, *, timeout: float = 10.0):
        self.address = address
        self.timeout = timeout
        self._family, self._target = parse_address(address)
        self._socket: socket.socket | None = None
        self._reader: threading.Thread | None = None
        self._changed = threading.Condition()
        self._vectors: dict[tuple[str, str], Vector] = {}
        self._serial = 0
        self.lost: str = ""
        self.messages: list[str] = []

    def connect(self) -> None:
        """Open the connection and ask for every property."""
        connection = socket.socket(self._family, socket.SOCK_STREAM)
        try:
            connection.settimeout(self.timeout)
            connection.connect(self._target)
        except OSError as error:
            connection.close()
            raise MountError(
                f"cannot connect to the INDI server at {self.address}: {error}"
            ) from None
        connection.settimeout(None)
        self._socket, self.lost = connection, ""
        self._reader = threading.Thread(target=self._read, name="indi-reader", daemon=True)
        self._reader.start()
        self._send(ElementTree.Element("getProperties", version="1.7"))

    def close(self) -> None:
        """Close the connection (never raises)."""
        connection, self._socket = self._socket, None
        if connection is not None:
            try:
                connection.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            connection.close()
        if self._reader is not None and self._reader is not threading.current_thread():
            self._reader.join(timeout=2.0)

    @property
    def connected(self) -> bool:
        return self._socket is not None and not self.lost

    def vector(self, device: str, name: str) -> Vector | None:
        """The property as last announced, or None."""
        with self._changed:
            return self._vectors.get((device, name))

    def devices(self) -> list[str]:
        """Names of the devices the server has announced."""
        with self._changed:
            return sorted({device for device, _ in self._vectors})

    def serial(self) -> int:
        """A counter that grows with every update received."""
        with self._changed:
            return self._serial

    def wait(self, test: Callable[[], object], what: str, timeout: float | None = None):
        """Wait until ``test()`` returns something true, and return it.

        Raises `MountError` naming ``what`` on timeout or when the connection is lost.
        """
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        with self._changed:
            while True:
                result = test()
                if result:
                    return result
                if self.lost:
                    raise MountError(
                        f"lost the INDI server at {self.address} while {what}: {self.lost}"
                    )
                left = deadline - time.monotonic()
                if left <= 0:
                    raise MountError(
                        f"the INDI server at {self.address} did not answer within "
                        f"{self.timeout if timeout is None else timeout:g} s while {what}"
                    )
                self._changed.wait(min(left, 0.5))

    def send(self, kind: str, device: str, name: str, values: dict) -> None:
        """Send a ``new{kind}Vector`` setting the given elements."""
        if kind not in ("Number", "Switch", "Text"):
            raise ValueError(f"cannot send a {kind} vector")
        vector = ElementTree.Element(f"new{kind}Vector", device=device, name=name)
        for element, value in values.items():
            item = ElementTree.SubElement(vector, f"one{kind}", name=element)
            if kind == "Switch":
                item.text = "On" if value else "Off"
            elif kind == "Number":
                item.text = repr(float(value))
            else:
                item.text = str(value)
        self._send(vector)

    def _send(self, element: ElementTree.Element) -> None:
        connection = self._socket
        if connection is None or self.lost:
            raise MountError(
                f"not connected to the INDI server at {self.address}"
                + (f": {self.lost}" if self.lost else "")
            )
        try:
            connection.sendall(ElementTree.tostring(element))
        except OSError as error:
            self._lose(f"sending failed: {error}")
            raise MountError(f"cannot send to the INDI server at {self.address}: {error}") from None

    def _lose(self, reason: str) -> None:
        with self._changed:
            if not self.lost:
                self.lost = reason
            self._changed.notify_all()

    def _read(self) -> None:
        parser = ElementTree.XMLPullParser(events=("start", "end"))
        parser.feed(b"<indi>")
        depth = 0
        connection = self._socket
        try:
            while True:
                data = connection.recv(65536)
                if not data:
                    self._lose("the server closed the connection")
                    return
                parser.feed(data)
                for event, element in parser.read_events():
                    depth += 1 if event == "start" else -1
                    if event == "end" and depth == 1:
                        self._handle(element)
                        element.clear()
        except ElementTree.ParseError as error:
            self._lose(f"the server sent something that is not INDI XML ({error})")
        except OSError as error:
            self._lose(f"the connection failed ({error})")

    def _handle(self, element: ElementTree.Element) -> None:
        tag, device, name = element.tag, element.get("device", ""), element.get("name", "")
        with self._changed:
            self._serial += 1
            if tag == "delProperty":
                for key in [k for k in self._vectors if k[0] == device and name in ("", k[1])]:
                    del self._vectors[key]
            elif tag == "message":
                self.messages = [*self.messages[-49:], element.get("message", "")]
            elif match := _VECTOR.match(tag):
                self._update(match.group(1), match.group(2), device, name, element)
            self._changed.notify_all()

    def _update(self, verb: str, kind: str, device, name, element) -> None:
        if kind not in _KINDS:
            return
        vector = self._vectors.get((device, name))
        if vector is None:
            if verb != "def":
                return  # an update of a property never defined: ignore it
            vector = self._vectors[(device, name)] = Vector(device, name, kind)
        vector.state = element.get("state", vector.state)
        vector.message = element.get("message", "")
        vector.serial = self._serial
        for item in element:
            text = (item.text or "").strip()
            value = _number(text) if kind == "Number" else text
            vector.values[item.get("name", "")] = value if kind != "Switch" else text == "On"
