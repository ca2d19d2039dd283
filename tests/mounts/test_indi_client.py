"""The INDI client and `IndiMount` against a scripted server on a socket file.

The scripted server plays what a real indiserver sends (the same XML elements), to
test what the telescope simulator cannot do: refuse to connect, lack GUIDE_RATE,
send a value that is not a number, go quiet, stop reading.
"""

from __future__ import annotations

import dataclasses
import gc
import math
import socket
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from xml.etree import ElementTree

import pytest

from donutguide.mounts.base import Direction, MountError, MountRefused
from donutguide.mounts.indi import IndiMount
from donutguide.mounts.indi_client import IndiClient, _number, parse_address
from donutguide.mounts.reconnecting import ReconnectingMount

DEVICE = "Fake Mount"


def vector(verb: str, kind: str, name: str, values: dict, state: str = "Ok", **extra) -> bytes:
    """A ``def*Vector`` or ``set*Vector`` element as a driver sends it."""
    element = ElementTree.Element(
        f"{verb}{kind}Vector", device=DEVICE, name=name, state=state, **extra
    )
    for key, value in values.items():
        item = ElementTree.SubElement(element, f"{'def' if verb == 'def' else 'one'}{kind}")
        item.set("name", key)
        if isinstance(value, bool):
            item.text = "On" if value else "Off"
        else:
            item.text = value if isinstance(value, str) else repr(value)
    return ElementTree.tostring(element)


def connection(on: bool, verb: str = "def", state: str = "Ok", **extra) -> bytes:
    return vector(
        verb, "Switch", "CONNECTION", {"CONNECT": on, "DISCONNECT": not on}, state, **extra
    )


def message(text: str) -> bytes:
    return ElementTree.tostring(ElementTree.Element("message", device=DEVICE, message=text))


PULSES = [
    vector(
        "def", "Number", "TELESCOPE_TIMED_GUIDE_NS", {"TIMED_GUIDE_N": 0.0, "TIMED_GUIDE_S": 0.0}
    ),
    vector(
        "def", "Number", "TELESCOPE_TIMED_GUIDE_WE", {"TIMED_GUIDE_W": 0.0, "TIMED_GUIDE_E": 0.0}
    ),
    vector("def", "Number", "EQUATORIAL_EOD_COORD", {"RA": 10.0, "DEC": 45.0}),
]
GUIDE_RATE = vector("def", "Number", "GUIDE_RATE", {"GUIDE_RATE_WE": 0.5, "GUIDE_RATE_NS": 0.25})


@pytest.fixture
def folder():
    # A short path: a socket file's name must stay under ~100 characters.
    with tempfile.TemporaryDirectory(prefix="dg-indi-") as name:
        yield Path(name)


@pytest.fixture
def listener(folder):
    """A listening socket file, and its INDI address."""
    path = folder / "indi.sock"
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    server.bind(str(path))
    server.listen(4)
    server.settimeout(10)
    try:
        yield server, f"unix:{path}"
    finally:
        server.close()


@pytest.fixture
def stream(listener):
    """A connected client and the server's end of its connection."""
    server, address = listener
    client = IndiClient(address, timeout=10)
    client.connect()
    peer, _ = server.accept()
    peer.settimeout(10)
    try:
        yield client, peer
    finally:
        client.close()
        peer.close()


class ScriptedServer:
    """Answers each element the client sends with ``answer(element)``, one at a time.

    The replies are bytes to send, or a float: seconds to pause (a driver busy
    before it answers the next request). ``closed`` is set when the client hangs up.
    """

    def __init__(self, listener, answer: Callable[[ElementTree.Element], list]):
        self.listener, self.address = listener
        self.answer = answer
        self.closed = threading.Event()
        self.received: list[ElementTree.Element] = []
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        try:
            peer, _ = self.listener.accept()
        except OSError:
            return
        with peer:
            parser = ElementTree.XMLPullParser(events=("start", "end"))
            parser.feed(b"<client>")
            depth = 0
            try:
                while data := peer.recv(65536):
                    parser.feed(data)
                    for event, element in parser.read_events():
                        depth += 1 if event == "start" else -1
                        if event == "end" and depth == 1:
                            self.received.append(element)
                            for reply in self.answer(element):
                                if isinstance(reply, float):
                                    time.sleep(reply)
                                else:
                                    peer.sendall(reply)
            except OSError:
                pass
        self.closed.set()

    def stop(self) -> None:
        self.listener.close()
        self._thread.join(timeout=10)


def driver(*, connected: bool, on_connect: list, properties: list = PULSES):
    """An ``answer`` that behaves like an INDI driver with one device."""

    state = {"on": connected}

    def answer(element: ElementTree.Element) -> list:
        if element.tag == "getProperties":
            if element.get("name") == "CONNECTION":  # asked again: define it again
                return [connection(state["on"])]
            return [connection(connected), *(properties if connected else [])]
        if element.tag == "newSwitchVector" and element.get("name") == "CONNECTION":
            state["on"] = connection(True, "set") in on_connect
            return on_connect
        return []

    return answer


@pytest.fixture
def scripted(listener):
    servers = []

    def start(answer) -> ScriptedServer:
        servers.append(ScriptedServer(listener, answer))
        return servers[-1]

    yield start
    for server in servers:
        server.stop()


def _readers(address: str) -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == f"indi-reader {address}" and t.is_alive()]


# -- addresses and numbers ---------------------------------------------------------------


def test_addresses_are_unix_files_or_host_port_with_ipv6_in_brackets():
    assert parse_address("unix:/run/indi.sock") == (socket.AF_UNIX, "/run/indi.sock")
    assert parse_address("[::1]:7624") == (socket.AF_UNSPEC, ("::1", 7624))
    assert parse_address("observatory.local:7624") == (
        socket.AF_UNSPEC,
        ("observatory.local", 7624),
    )
    with pytest.raises(MountError, match=r"in brackets, e\.g\. \[::1\]:7624"):
        parse_address("::1:7624")
    with pytest.raises(MountError, match="is not host:port"):
        parse_address("localhost")
    with pytest.raises(MountError, match="names no socket file"):
        parse_address("unix:")


def test_numbers_are_decimal_or_sexagesimal_and_nan_otherwise():
    assert _number(" 1e3 ") == 1000.0
    assert _number("12:30:00") == 12.5
    assert _number("-12 30") == -12.5
    assert math.isnan(_number(""))
    assert math.isnan(_number("n/a"))


@pytest.mark.parametrize(
    "family, host, address",
    [
        (socket.AF_INET6, "::1", "[::1]:{port}"),
        (socket.AF_INET, "127.0.0.1", "localhost:{port}"),
    ],
)
def test_tcp_addresses_are_resolved_ipv6_included(family, host, address):
    server = socket.socket(family, socket.SOCK_STREAM)
    try:
        try:
            server.bind((host, 0))
        except OSError as error:
            pytest.skip(f"cannot listen on {host} here: {error}")
        server.listen(1)
        server.settimeout(10)
        client = IndiClient(address.format(port=server.getsockname()[1]), timeout=10)
        client.connect()
        peer, _ = server.accept()
        with peer:
            peer.settimeout(10)
            assert peer.recv(4096).startswith(b"<getProperties")
            client.close()
    finally:
        server.close()


# -- the reader ------------------------------------------------------------------------


def test_a_value_that_is_not_a_number_is_nan_and_the_reader_goes_on(stream):
    client, peer = stream
    peer.sendall(vector("def", "Number", "EQUATORIAL_EOD_COORD", {"RA": "", "DEC": "45"}))
    peer.sendall(vector("def", "Number", "GUIDE_RATE", {"GUIDE_RATE_WE": 0.5}))
    rate = client.wait(lambda: client.vector(DEVICE, "GUIDE_RATE"), "reading GUIDE_RATE")
    assert rate.values["GUIDE_RATE_WE"] == 0.5
    coordinates = client.vector(DEVICE, "EQUATORIAL_EOD_COORD").values
    assert math.isnan(coordinates["RA"]) and coordinates["DEC"] == 45.0
    assert client.connected and not client.lost


def test_an_unexpected_failure_of_the_reader_is_a_lost_connection(stream, monkeypatch):
    client, peer = stream

    def broken(self, element):
        raise RuntimeError("boom")

    monkeypatch.setattr(IndiClient, "_handle", broken)
    peer.sendall(connection(True))
    with pytest.raises(MountError, match=r"lost the INDI server .*RuntimeError: boom"):
        client.wait(lambda: False, "waiting for anything")
    assert not client.connected


def test_memory_stays_flat_over_a_night_of_updates(stream):
    client, peer = stream
    peer.sendall(vector("def", "Number", "EQUATORIAL_EOD_COORD", {"RA": 0.0, "DEC": 45.0}))
    client.wait(lambda: client.vector(DEVICE, "EQUATORIAL_EOD_COORD"), "defining")
    updates = b"".join(
        vector("set", "Number", "EQUATORIAL_EOD_COORD", {"RA": i / 1000, "DEC": 45.0})
        for i in range(1000)
    )
    gc.collect()
    before = sum(isinstance(o, ElementTree.Element) for o in gc.get_objects())
    for _ in range(5):
        peer.sendall(updates)
    peer.sendall(vector("set", "Number", "EQUATORIAL_EOD_COORD", {"RA": -1.0, "DEC": 45.0}))
    client.wait(
        lambda: client.vector(DEVICE, "EQUATORIAL_EOD_COORD").values["RA"] == -1.0, "updating"
    )
    gc.collect()
    after = sum(isinstance(o, ElementTree.Element) for o in gc.get_objects())
    assert after - before < 100  # 5001 updates of 3 elements each were parsed


def test_a_quiet_server_is_not_a_lost_one(listener):
    server, address = listener
    client = IndiClient(address, timeout=0.2)  # the reader's receive times out often
    client.connect()
    peer, _ = server.accept()
    try:
        time.sleep(1.0)  # several receive timeouts, no data
        peer.sendall(connection(True))
        assert client.wait(lambda: client.vector(DEVICE, "CONNECTION"), "listening")
        assert client.connected and not client.lost
    finally:
        client.close()
        peer.close()


def test_sending_to_a_server_that_stopped_reading_fails_after_the_timeout(listener):
    server, address = listener
    client = IndiClient(address, timeout=0.5)
    client.connect()
    peer, _ = server.accept()  # and never read from
    failures = []

    def send_a_lot():
        try:
            for _ in range(100):
                client.send("Text", DEVICE, "NOTE", {"TEXT": "x" * 1_000_000})
        except MountError as error:
            failures.append(str(error))

    sender = threading.Thread(target=send_a_lot, daemon=True)
    try:
        sender.start()
        sender.join(timeout=120)  # only a guard: with no timeout on the socket it would hang
        assert not sender.is_alive()
        assert failures and "cannot send to the INDI server" in failures[0]
        assert "timed out" in client.lost and not client.connected
    finally:
        client.close()
        peer.close()
        sender.join(timeout=10)


def test_vectors_are_snapshots_that_later_updates_do_not_change(stream):
    client, peer = stream
    peer.sendall(vector("def", "Number", "EQUATORIAL_EOD_COORD", {"RA": 1.0, "DEC": 10.0}))
    first = client.wait(lambda: client.vector(DEVICE, "EQUATORIAL_EOD_COORD"), "defining")
    peer.sendall(vector("set", "Number", "EQUATORIAL_EOD_COORD", {"RA": 2.0, "DEC": 20.0}))
    second = client.wait(
        lambda: (v := client.vector(DEVICE, "EQUATORIAL_EOD_COORD")).serial > first.serial and v,
        "updating",
    )
    assert dict(first.values) == {"RA": 1.0, "DEC": 10.0}
    assert dict(second.values) == {"RA": 2.0, "DEC": 20.0}
    with pytest.raises(TypeError):
        first.values["RA"] = 3.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        first.state = "Alert"
    assert dict(client.vector(DEVICE, "EQUATORIAL_EOD_COORD").values) == {"RA": 2.0, "DEC": 20.0}


# -- IndiMount against a scripted driver ---------------------------------------------------

_FAILURE = "[ERROR] Failed to open /dev/ttyUSB0: No such file or directory"


def test_a_driver_that_refuses_to_connect_is_an_error_at_once_with_its_reason(scripted):
    on_connect = [message(_FAILURE), connection(False, "set", "Alert")]
    server = scripted(driver(connected=False, on_connect=on_connect))
    mount = IndiMount(server.address, DEVICE, timeout=30)  # a timeout would take 30 s
    with pytest.raises(MountError, match="failed to connect") as caught:
        mount.connect()
    assert _FAILURE in str(caught.value) and "did not answer" not in str(caught.value)


_FAILURES = {
    "refused": ([connection(False, "set", "Alert", message="port busy")], "port busy"),
    "no answer": ([], "did not answer within 1 s"),
    "no pulses": ([connection(True, "set"), PULSES[2]], "cannot be pulse-guided"),
}


@pytest.mark.parametrize("failure", _FAILURES)
def test_a_failed_connection_closes_the_client(scripted, failure):
    on_connect, expected = _FAILURES[failure]
    server = scripted(driver(connected=False, on_connect=on_connect, properties=[]))
    mount = IndiMount(server.address, DEVICE, timeout=1.0)
    with pytest.raises(MountError, match=expected):
        mount.connect()
    assert server.closed.wait(timeout=10)  # the server saw the client hang up
    assert not mount.client.connected
    assert not _readers(server.address)


def test_guide_rates_are_known_as_soon_as_connect_returns(scripted):
    # Like a real driver: on connecting it defines its properties, GUIDE_RATE last.
    on_connect = [connection(True, "set"), *PULSES, 0.5, GUIDE_RATE]
    server = scripted(driver(connected=False, on_connect=on_connect))
    mount = IndiMount(server.address, DEVICE, timeout=10).connect()
    try:
        assert mount.guide_rates() == (0.5, 0.25)
        assert str(mount) == f"INDI device {DEVICE!r} at {server.address}"
        assert repr(mount) == f"IndiMount({server.address!r}, {DEVICE!r})"
    finally:
        mount.close()


def test_a_driver_without_guide_rate_is_a_refusal_not_a_lost_mount(scripted):
    server = scripted(driver(connected=True, on_connect=[]))
    mount = IndiMount(server.address, DEVICE, timeout=30).connect()  # a wait would take 30 s
    try:
        with pytest.raises(MountRefused, match=r"does not report GUIDE_RATE.*observatory\.toml"):
            mount.guide_rates()
        assert mount.client.connected
    finally:
        mount.close()


def test_the_drivers_warnings_and_errors_are_told_once(scripted):
    on_connect = [
        message("[WARNING] Mount is parked"),  # said while connecting: news too
        connection(True, "set"),
        *PULSES,
        GUIDE_RATE,
        message("[INFO] Mount is unparked."),
    ]
    connected = driver(connected=False, on_connect=on_connect)
    said = [
        message("[INFO] Timed guide North 100 ms"),
        message("[WARNING] Mount is close to the meridian limit"),
        message("[ERROR] Motor stalled on the DEC axis"),
    ]

    def answer(element: ElementTree.Element) -> list:
        if element.tag == "newNumberVector":
            values = {"TIMED_GUIDE_N": 100.0, "TIMED_GUIDE_S": 0.0}
            return [*said, vector("set", "Number", element.get("name"), values, "Busy")]
        return connected(element)

    server = scripted(answer)
    events: list[str] = []
    mount = ReconnectingMount(
        lambda: IndiMount(server.address, DEVICE, timeout=10).connect(), on_event=events.append
    )
    mount.connect()
    try:
        mount.relay()
        assert events == ["the mount's driver says: [WARNING] Mount is parked"]  # not INFO
        assert mount.pulse_guide(Direction.NORTH, 100).applied_ms == 100
        mount.relay()
        told = [e for e in events if "driver says" in e]
        assert told == [
            "the mount's driver says: [WARNING] Mount is parked",
            "the mount's driver says: [WARNING] Mount is close to the meridian limit",
            "the mount's driver says: [ERROR] Motor stalled on the DEC axis",
        ]
        mount.relay()  # each is told once
        assert len([e for e in events if "driver says" in e]) == 3
    finally:
        mount.close()
