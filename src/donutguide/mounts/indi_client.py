"""A small client of the INDI XML protocol (version 1.7), enough to drive a mount.

The server sends a stream of XML elements without a root: property definitions
(``defNumberVector`` ...), updates (``setNumberVector`` ...), ``delProperty`` and
``message``. A reader thread parses them as they come and keeps the latest state
of every property; callers wait on a condition for the change they expect. The
client never sends anything but ``getProperties`` and ``new*Vector`` elements,
built with an XML library (names and values are escaped, never formatted in).

Addresses are ``host:port`` (TCP, by name, IPv4 or ``[IPv6]``) or
``unix:/path/to/socket`` (a local socket file, for a server that must not listen
on the network).
"""

from __future__ import annotations

import base64
import binascii
import dataclasses
import math
import re
import socket
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from xml.etree import ElementTree

from donutguide.mounts.base import MountError

__all__ = ["IndiClient", "Message", "Vector", "parse_address"]

_KINDS = ("Number", "Switch", "Text", "Light", "BLOB")
_VECTOR = re.compile(r"^(def|set)(Number|Switch|Text|Light|BLOB)Vector$")
_KEPT_MESSAGES = 50


def parse_address(address: str) -> tuple[int, object]:
    """``(socket family, socket address)`` for ``host:port`` or ``unix:/path``.

    The family is ``AF_UNIX`` for a socket file and ``AF_UNSPEC`` for TCP, where the
    host name is resolved (IPv4 or IPv6) when connecting.
    """
    if address.startswith("unix:"):
        path = address[len("unix:") :]
        if not path:
            msg = f"INDI address {address!r} names no socket file (expected unix:/path/to/socket)"
            raise MountError(msg)
        family = getattr(socket, "AF_UNIX", None)
        if family is None:
            msg = f"INDI address {address!r}: this system has no socket files; give host:port"
            raise MountError(msg)
        return family, path
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        msg = (
            f"INDI address {address!r} is not host:port "
            "(e.g. 127.0.0.1:7624, localhost:7624, [::1]:7624 or unix:/path/to/socket)"
        )
        raise MountError(msg)
    bracketed = host.startswith("[") and host.endswith("]")
    if ":" in host and not bracketed:
        msg = f"INDI address {address!r}: write an IPv6 host in brackets, e.g. [::1]:7624"
        raise MountError(msg)
    return socket.AF_UNSPEC, (host[1:-1] if bracketed else host, int(port))


def _number(text: str) -> float:
    """An INDI number: decimal, or sexagesimal ``d:m:s`` / ``d m s``; NaN for anything else."""
    text = text.strip()
    try:
        return float(text)
    except ValueError:
        pass
    parts = re.split(r"[:\s]+", text)
    try:
        value = sum(abs(float(p)) / 60.0**k for k, p in enumerate(parts))
    except ValueError:
        return math.nan
    return -value if parts[0].startswith("-") else value


@dataclass(frozen=True)
class Vector:
    """The state of one property as of one update (a snapshot: never changes).

    ``values`` maps element names to floats (Number), bools (Switch), strings, or the
    decoded bytes of a BLOB (``formats`` then gives each BLOB's format, e.g. ``.fits``).
    """

    device: str
    name: str
    kind: str
    state: str = "Idle"
    values: Mapping[str, float | bool | str | bytes] = field(
        default_factory=lambda: MappingProxyType({})
    )
    serial: int = 0
    message: str = ""
    formats: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))


@dataclass(frozen=True)
class Message:
    """A ``message`` element of the server (``device`` is "" for the server's own)."""

    device: str
    text: str
    serial: int


class IndiClient:
    """One connection to an INDI server, with the properties it has announced.

    Parameters
    ----------
    address : str
        ``host:port``, ``[ipv6]:port`` or ``unix:/path``.
    timeout : float
        Seconds to wait for the connection, for any send to complete, and the
        default for `wait`.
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
        self.messages: list[Message] = []

    def connect(self) -> None:
        """Open the connection and ask for every property."""
        self.close()
        connection = self._open()
        with self._changed:
            self._vectors.clear()
            self.messages = []
            self._socket, self.lost = connection, ""
        self._reader = threading.Thread(
            target=self._read, args=(connection,), name=f"indi-reader {self.address}", daemon=True
        )
        self._reader.start()
        try:
            self._send(ElementTree.Element("getProperties", version="1.7"))
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """Close the connection (never raises)."""
        with self._changed:
            connection, self._socket = self._socket, None
            if connection is not None and not self.lost:
                self.lost = "the connection was closed by this client"
            self._changed.notify_all()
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
        """The property as last announced (an unchanging snapshot), or None."""
        with self._changed:
            return self._vectors.get((device, name))

    def devices(self) -> list[str]:
        """Names of the devices the server has announced."""
        with self._changed:
            return sorted({device for device, _ in self._vectors})

    def serial(self) -> int:
        """A counter that grows with every element received."""
        with self._changed:
            return self._serial

    def messages_for(self, device: str, since: int = 0, until: float = math.inf) -> list[str]:
        """Texts of the server's messages about ``device`` received after serial ``since``
        (and up to serial ``until``)."""
        with self._changed:
            return [
                m.text for m in self.messages if m.device == device and since < m.serial <= until
            ]

    def wait(self, test: Callable[[], object], what: str, timeout: float | None = None):
        """Wait until ``test()`` returns something true, and return it.

        ``test`` runs under the client's lock: the properties it reads come from one
        moment of the stream. Raises `MountError` naming ``what`` on timeout or when
        the connection is lost.
        """
        timeout = self.timeout if timeout is None else timeout
        deadline = time.monotonic() + timeout
        with self._changed:
            while True:
                result = test()
                if result:
                    return result
                if self.lost:
                    msg = f"lost the INDI server at {self.address} while {what}: {self.lost}"
                    raise MountError(msg)
                left = deadline - time.monotonic()
                if left <= 0:
                    msg = (
                        f"the INDI server at {self.address} did not answer within "
                        f"{timeout:g} s while {what}"
                    )
                    raise MountError(msg)
                self._changed.wait(min(left, 0.5))

    def sync(self, device: str, name: str, what: str) -> None:
        """Wait until everything ``device`` sent so far has been received.

        Asks the device to define ``name`` again: a driver answers requests in
        order, so once that definition arrives, all it sent before has too.
        """
        before = self.serial()
        self._send(ElementTree.Element("getProperties", version="1.7", device=device, name=name))
        self.wait(
            lambda: (v := self.vector(device, name)) is not None and v.serial > before,
            what,
        )

    def send(self, kind: str, device: str, name: str, values: dict) -> None:
        """Send a ``new{kind}Vector`` setting the given elements."""
        if kind not in ("Number", "Switch", "Text"):
            msg = f"cannot send a {kind!r} vector (expected 'Number', 'Switch' or 'Text')"
            raise ValueError(msg)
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

    def enable_blobs(self, device: str, name: str = "", mode: str = "Also") -> None:
        """Ask the server to send ``device``'s BLOBs (``name``: one property) on this
        connection: ``"Also"`` with the other properties, ``"Only"``, or ``"Never"``."""
        element = ElementTree.Element(
            "enableBLOB", device=device, **({"name": name} if name else {})
        )
        element.text = mode
        self._send(element)

    # -- inside ------------------------------------------------------------------------

    def _open(self) -> socket.socket:
        """A connected socket, keeping ``timeout`` so that sends cannot block forever."""
        try:
            if self._family == socket.AF_UNSPEC:
                return socket.create_connection(self._target, timeout=self.timeout)
            connection = socket.socket(self._family, socket.SOCK_STREAM)
            try:
                connection.settimeout(self.timeout)
                connection.connect(self._target)
            except BaseException:
                connection.close()
                raise
            return connection
        except OSError as error:
            msg = f"cannot connect to the INDI server at {self.address}: {error}"
            raise MountError(msg) from None

    def _send(self, element: ElementTree.Element) -> None:
        connection = self._socket
        if connection is None or self.lost:
            msg = f"not connected to the INDI server at {self.address}" + (
                f": {self.lost}" if self.lost else ""
            )
            raise MountError(msg)
        try:
            connection.sendall(ElementTree.tostring(element))
        except OSError as error:  # a timeout too: part may have gone, the stream is broken
            self._lose(connection, f"sending failed: {error}")
            msg = f"cannot send to the INDI server at {self.address}: {error}"
            raise MountError(msg) from None

    def _lose(self, connection: socket.socket, reason: str) -> None:
        """Mark ``connection`` as lost (ignored when it is not the current one)."""
        with self._changed:
            if connection is self._socket and not self.lost:
                self.lost = reason
            self._changed.notify_all()

    def _read(self, connection: socket.socket) -> None:
        """The reader thread: parse the stream, hand each top-level element to `_handle`.

        The stream has no root, so a synthetic ``<indi>`` is fed first; each element
        is removed from it once handled, so that memory stays flat all night.
        """
        parser = ElementTree.XMLPullParser(events=("start", "end"))
        parser.feed(b"<indi>")
        root: ElementTree.Element | None = None
        depth = 0
        try:
            while True:
                try:
                    data = connection.recv(65536)
                except TimeoutError:
                    continue  # a quiet server: no data yet
                if not data:
                    self._lose(connection, "the server closed the connection")
                    return
                parser.feed(data)
                for event, element in parser.read_events():
                    if event == "start":
                        depth += 1
                        root = element if root is None else root
                        continue
                    depth -= 1
                    if depth == 1:
                        self._handle(element)
                        root.remove(element)
        except ElementTree.ParseError as error:
            self._lose(connection, f"the server sent something that is not INDI XML ({error})")
        except OSError as error:
            self._lose(connection, f"the connection failed ({error})")
        except Exception as error:  # a reader that dies silently would hide the loss
            self._lose(
                connection,
                f"the INDI client failed on what the server sent ({type(error).__name__}: {error})",
            )

    def _handle(self, element: ElementTree.Element) -> None:
        tag, device, name = element.tag, element.get("device", ""), element.get("name", "")
        with self._changed:
            self._serial += 1
            if tag == "delProperty":
                for key in [k for k in self._vectors if k[0] == device and name in ("", k[1])]:
                    del self._vectors[key]
            elif tag == "message":
                message = Message(device, element.get("message", ""), self._serial)
                self.messages = [*self.messages[1 - _KEPT_MESSAGES :], message]
            elif match := _VECTOR.match(tag):
                self._update(match.group(1), match.group(2), device, name, element)
            self._changed.notify_all()

    def _update(self, verb: str, kind: str, device, name, element) -> None:
        """Replace the snapshot of one property by a new one (called under the lock)."""
        if kind not in _KINDS:
            return
        old = self._vectors.get((device, name))
        if old is None:
            if verb != "def":
                return  # an update of a property never defined: ignore it
            old = Vector(device, name, kind)
        values, formats = dict(old.values), dict(old.formats)
        for item in element:
            text = (item.text or "").strip()
            if kind == "BLOB":
                if verb == "set":
                    values[item.get("name", "")] = _blob(text)
                    formats[item.get("name", "")] = item.get("format", "")
                continue
            if kind == "Number":
                values[item.get("name", "")] = _number(text)
            else:
                values[item.get("name", "")] = text == "On" if kind == "Switch" else text
        self._vectors[(device, name)] = dataclasses.replace(
            old,
            state=element.get("state", old.state),
            values=MappingProxyType(values),
            serial=self._serial,
            message=element.get("message", ""),
            formats=MappingProxyType(formats),
        )


def _blob(text: str) -> bytes:
    """The bytes of a BLOB's base64 text (empty when it is not base64)."""
    try:
        return base64.b64decode("".join(text.split()), validate=True)
    except (binascii.Error, ValueError):
        return b""
