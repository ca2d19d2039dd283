"""A PHD2-compatible event server: imaging programs drive the guider as they drive PHD2.

TCP, one compact JSON object a line, CRLF. On connect a client gets
``Version``, the catch-up events and ``AppState``; then every event, and an
answer to each JSON-RPC request that has an ``id``. Each client has a bounded
queue of messages of its own: a client that stops reading is dropped when its
queue fills, and the guider never waits for it.

A connection whose first line is an HTTP request line is closed at once: no
JSON-RPC client sends one, and a web page could otherwise have a browser post
JSON lines to the port (past the parse errors of its headers) and drive the mount.
The method and the protocol name may be in any case (``post / http/1.1``).

The server outlives its clients: a line nested too deeply for the parser is a
parse error like any other, a reset is no more than a closed connection, at most
``max_clients`` are served at once (the next ones are told so and closed), and when
the system runs out of file descriptors the accept loop says so once, waits and
goes on accepting.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import queue
import re
import socket
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from donutguide import __version__
from donutguide.errors import DonutguideError, InputError
from donutguide.guide.events import EventBus
from donutguide.serve.control import Control
from donutguide.serve.phd2_events import Phd2Events
from donutguide.serve.phd2_methods import INVALID_PARAMS, RpcError, call

__all__ = ["MAX_REQUEST", "Phd2Server"]

MAX_REQUEST = 1024
"""Bytes: a longer request line is refused, as PHD2 does."""
_PARSE_ERROR, _INVALID_REQUEST, _INTERNAL = -32700, -32600, -32603
_CONTROL_FAILED = 1
_BASE_PORT = 4400
_POLL = 0.2  # s: how often idle threads look whether the server is closing
_SEND_BUFFER = 256 * 1024  # bytes the system may hold for a client that does not read
# "POST / HTTP/1.1" in any case: a browser (or a script posing as one), not a client
_HTTP = re.compile(rb"^[A-Za-z]+ +\S+ +HTTP/\d", re.IGNORECASE)
_OUT_OF = {errno.EMFILE, errno.ENFILE, errno.ENOBUFS, errno.ENOMEM}  # accept may go on after
_BACK_OFF = (0.05, 2.0)  # s: the first and the longest wait after running out of descriptors


def _finite(value: Any) -> Any:
    """``value`` with every NaN or infinity as null (JSON has no word for them)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def _line(message: dict | list) -> bytes:
    return (json.dumps(_finite(message), separators=(",", ":")) + "\r\n").encode()


class _Client:
    """One connection: its queue of lines to send, and the thread that sends them."""

    def __init__(self, sock: socket.socket, address, size: int, gone):
        self.sock, self.address = sock, address
        self.outbox: queue.Queue[bytes | None] = queue.Queue(maxsize=size)
        self.gone = gone
        self.closed = threading.Event()

    def send(self, line: bytes) -> None:
        """Queue a line; a client too far behind is dropped, never waited for."""
        try:
            self.outbox.put_nowait(line)
        except queue.Full:
            self.close()

    def write(self) -> None:
        while not self.closed.is_set():
            try:
                line = self.outbox.get(timeout=_POLL)
            except queue.Empty:
                continue
            try:
                self.sock.sendall(line)
            except OSError:
                break
        self.close()

    def close(self) -> None:
        if self.closed.is_set():
            return
        self.closed.set()
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.sock.close()
        self.gone(self)


class Phd2Server:
    """Serves PHD2's protocol for ``control``, with the events of ``bus``.

    Parameters
    ----------
    control : Control
    bus : EventBus
        The guider's events.
    host : str
        Address to listen on (127.0.0.1: this computer only; the protocol has no
        authentication).
    port : int
        TCP port (PHD2's instance n listens on 4400 + n − 1); 0 picks a free one.
    mount : str
        The mount's name in ``GuideStep``.
    client_queue : int
        Messages a client may fall behind by before it is dropped.
    max_clients : int
        Connections served at once; one more is told so and closed.
    say : callable or None
        Where the server's own troubles are told (one line each); None: standard error.
    """

    def __init__(
        self,
        control: Control,
        bus: EventBus,
        *,
        host: str = "127.0.0.1",
        port: int = _BASE_PORT,
        mount: str = "Mount",
        client_queue: int = 2000,
        max_clients: int = 64,
        say: Callable[[str], None] | None = None,
    ):
        self.control, self.bus, self.host = control, bus, host
        self.client_queue, self.max_clients = client_queue, max_clients
        self._say = say or _stderr
        self._listener = socket.create_server((host, port), reuse_port=False)
        self._listener.settimeout(_POLL)
        self.port = self._listener.getsockname()[1]
        self.events = Phd2Events(instance=max(1, self.port - _BASE_PORT + 1), mount=mount)
        self._clients: set[_Client] = set()
        self._lock = threading.RLock()
        self._closing = threading.Event()
        self._subscription = bus.queue()
        self._threads = [
            threading.Thread(target=self._accept, name="phd2-accept", daemon=True),
            threading.Thread(target=self._pump, name="phd2-events", daemon=True),
        ]

    def start(self) -> Phd2Server:
        """Start listening and relaying events; returns the server."""
        self.events.state = self.control.state()
        for thread in self._threads:
            thread.start()
        return self

    def close(self) -> None:
        """Stop: close every connection and the listening socket."""
        self._closing.set()
        self._subscription.close()
        for thread in self._threads:
            if thread.is_alive():
                thread.join(timeout=5.0)
        self._listener.close()
        with self._lock:
            clients = list(self._clients)
        for client in clients:
            client.close()

    def __enter__(self) -> Phd2Server:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def clients(self) -> int:
        """How many clients are connected."""
        with self._lock:
            return len(self._clients)

    def _gone(self, client: _Client) -> None:
        with self._lock:
            self._clients.discard(client)

    def _accept(self) -> None:
        """Accept clients until closed; out of descriptors, say so once and wait."""
        wait = 0.0
        while not self._closing.is_set():
            try:
                sock, address = self._listener.accept()
            except TimeoutError:
                continue
            except OSError as error:
                if error.errno not in _OUT_OF or self._closing.is_set():
                    if not self._closing.is_set():
                        self._say(f"PHD2-compatible server: no more connections: {error}")
                    break
                wait = self._out_of_descriptors(error, wait)
                continue
            if wait:
                self._say("PHD2-compatible server: accepting connections again")
                wait = 0.0
            try:
                self._welcome(sock, address)
            except Exception as error:  # no thread, no buffer: that one only, never the loop
                sock.close()
                self._say(f"PHD2-compatible server: a connection dropped: {error}")

    def _out_of_descriptors(self, error: OSError, wait: float) -> float:
        """Wait after an accept that failed for want of resources; the next wait."""
        if not wait:
            self._say(
                f"PHD2-compatible server: cannot accept a connection: {error.strerror}; "
                "retrying (the clients connected are still served)"
            )
        wait = min(max(wait * 2, _BACK_OFF[0]), _BACK_OFF[1])
        self._closing.wait(wait)
        return wait

    def _welcome(self, sock: socket.socket, address) -> None:
        """Start serving one accepted connection (or tell it the server is full)."""
        sock.settimeout(None)
        if self.clients >= self.max_clients:
            message = f"too many clients: {self.max_clients} are connected, the limit"
            with contextlib.suppress(OSError):
                sock.sendall(_line(_error(None, _INTERNAL, message)))
            sock.close()
            return
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, _SEND_BUFFER)
        client = _Client(sock, address, self.client_queue, self._gone)
        with self._lock:  # catch-up first, then the events, in order
            for message in self._catch_up():
                client.send(_line(message))
            self._clients.add(client)
        try:
            threading.Thread(target=client.write, name="phd2-write", daemon=True).start()
            threading.Thread(
                target=self._read, args=(client,), name="phd2-read", daemon=True
            ).start()
        except RuntimeError:
            client.close()
            raise

    def _catch_up(self) -> list[dict]:
        """What a new client is told: Version, lock, star, calibration, state."""
        c, m, now = self.control, self.events.message, time.time()
        out = [
            m(
                "Version",
                now,
                PHDVersion=f"donutguide {__version__}",
                PHDSubver="",
                OverlapSupport=True,
                MsgVersion=1,
            )
        ]
        for name, point in (
            ("LockPositionSet", c.lock_position()),
            ("StarSelected", c.star_position()),
        ):
            if point is not None:
                out.append(m(name, now, X=round(point[0], 3), Y=round(point[1], 3)))
        if c.calibrated():
            out.append(m("CalibrationComplete", now, Mount=self.events.mount))
        state = c.state()
        if state == "Guiding":
            out.append(m("StartGuiding", now))
        elif state == "Paused":
            out.append(m("Paused", now))
        return [*out, m("AppState", now, State=state)]

    def _pump(self) -> None:
        while not self._closing.is_set():
            event = self._subscription.get(timeout=_POLL)
            if event is None:
                continue
            with self._lock:
                lines = [_line(message) for message in self.events.translate(event)]
                clients = list(self._clients)
            for client in clients:
                for line in lines:
                    client.send(line)

    def _read(self, client: _Client) -> None:
        """Read and answer the client's lines until it goes; nothing it sends ends the
        server, a reset ends only its connection."""
        try:
            self._read_lines(client)
        except Exception as error:  # never a traceback for a client: one line, and it goes
            self._say(f"PHD2-compatible server: a client dropped: {type(error).__name__}: {error}")
        client.close()

    def _read_lines(self, client: _Client) -> None:
        buffer, overlong, first = b"", False, True
        while not client.closed.is_set():
            try:
                data = client.sock.recv(4096)
            except OSError:
                break
            if not data:
                break
            buffer += data
            *lines, buffer = buffer.replace(b"\r", b"\n").split(b"\n")
            if first and (lines or len(buffer) > 16):
                first = False
                if _HTTP.match(lines[0] if lines else buffer):
                    break  # a browser's request: nothing of it is read
            for line in lines:
                if overlong:  # the rest of a refused line
                    overlong = False
                elif line.strip():
                    self._request(client, line)
            if len(buffer) > MAX_REQUEST:
                if not overlong:
                    self._refuse_long(client, len(buffer))
                buffer, overlong = b"", True

    def _refuse_long(self, client: _Client, size: int) -> None:
        message = f"request too long: over {size} bytes without a line end; the limit is "
        client.send(_line(_error(None, _INVALID_REQUEST, f"{message}{MAX_REQUEST} bytes")))

    def _request(self, client: _Client, line: bytes) -> None:
        if len(line) > MAX_REQUEST:
            message = f"request too long: {len(line)} bytes, the limit is {MAX_REQUEST}"
            client.send(_line(_error(None, _INVALID_REQUEST, message)))
            return
        try:
            request = json.loads(line)
        except (ValueError, UnicodeDecodeError, RecursionError) as error:
            shown = line[:40].decode(errors="replace")
            why = "nested too deeply" if isinstance(error, RecursionError) else error
            message = f"invalid JSON request: {why} in {shown!r}"
            client.send(_line(_error(None, _PARSE_ERROR, message)))
            return
        if isinstance(request, list):
            answers = [a for a in map(self._answer, request) if a is not None]
            if answers:
                client.send(_line(answers))
            return
        answer = self._answer(request)
        if answer is not None:
            client.send(_line(answer))

    def _answer(self, request) -> dict | None:
        """The response to one request, None for a notification (no id)."""
        if not isinstance(request, dict):
            message = f"a request must be a JSON object, got {type(request).__name__}"
            return _error(None, _INVALID_REQUEST, message)
        if "id" not in request:
            self._result(request)
            return None
        result = self._result(request)
        if isinstance(result, RpcError):
            return _error(request["id"], result.code, str(result))
        return {"jsonrpc": "2.0", "result": result, "id": request["id"]}

    def _result(self, request: dict):
        """What the method gives, or the `RpcError` to answer."""
        if "method" not in request:
            return RpcError(_INVALID_REQUEST, 'a request needs a "method"')
        try:
            return call(self.control, request["method"], request.get("params"))
        except RpcError as error:
            return error
        except InputError as error:
            return RpcError(INVALID_PARAMS, str(error))
        except DonutguideError as error:  # the guider cannot do it now: it says why
            return RpcError(_CONTROL_FAILED, str(error))
        except Exception as error:  # a client's request must never take the server down
            failed = f"{request['method']} failed: {type(error).__name__}: {error}"
            return RpcError(_INTERNAL, failed)


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _error(request_id, code: int, message: str) -> dict:
    return {"jsonrpc": "2.0", "error": {"code": code, "message": message}, "id": request_id}
