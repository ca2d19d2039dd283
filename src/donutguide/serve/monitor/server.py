"""The monitor's web server: the page, a small JSON API and server-sent events.

The standard library's threaded HTTP server is enough: a handful of browsers
on a LAN, read-only, one thread each. Every browser's event stream runs on its
own thread and reads the shared `MonitorState`; the guider never waits for a
browser, and a browser that stops reading is dropped after a write times out.

Routes: ``/`` (the page), ``/monitor.js``, ``/monitor.css``, ``/icon.svg``, ``/api/status``,
``/api/frames?since=N``, ``/api/frame.png`` (the latest frame) and
``/api/events`` (server-sent events: ``frames`` batches and ``status``).
Only these names are served: any other path, ``/../../etc/passwd`` and its
encoded forms included, is a 404. Listening on this machine only (a loopback
address, the default), a request must name this machine in its ``Host`` header
(``localhost``, a loopback address): a web page whose name was made to point here
(DNS rebinding) is refused with a 421 instead of reading the night; a Host header
that is not a host name at all (``[127.0.0.1]``) is a 400.

Pages are served from the state's snapshots (`MonitorState.frames_json`,
`MonitorState.status_json`) and the latest frame's PNG is made once per frame, so
browsers polling cost the guider's machine little; at most ``max_clients``
requests are served at once (the next get a 503). A browser that goes away
(a reset, a closed tab) is not an error: nothing is printed for it, and any other
failure of one request is one line, never a traceback.
"""

from __future__ import annotations

import ipaddress
import json
import select
import socket
import sys
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from urllib.parse import parse_qs, urlsplit

from donutguide.serve.monitor.png import encode_png, stretch
from donutguide.serve.monitor.state import MonitorState

__all__ = ["MonitorServer", "is_loopback"]

_ASSETS = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/index.html": ("index.html", "text/html; charset=utf-8"),
    "/monitor.js": ("monitor.js", "text/javascript; charset=utf-8"),
    "/monitor.css": ("monitor.css", "text/css; charset=utf-8"),
    "/icon.svg": ("icon.svg", "image/svg+xml"),
    "/favicon.ico": ("icon.svg", "image/svg+xml"),
}
_POLICY = "default-src 'self'; img-src 'self'; style-src 'self'; script-src 'self'"
_WRITE_TIMEOUT = 20.0  # s: a browser that reads nothing for this long is dropped
_KEEPALIVE = 15  # s between comments on a quiet stream
_BUSY = (
    b"HTTP/1.0 503 Service Unavailable\r\nContent-Type: text/plain; charset=utf-8\r\n"
    b"Retry-After: 1\r\nContent-Length: 30\r\n\r\ntoo many requests at once here\n"
)


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine only: ``localhost`` or a loopback address."""
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"


def _load_assets() -> dict[str, tuple[bytes, str]]:
    folder = resources.files("donutguide.serve.monitor") / "assets"
    return {route: ((folder / name).read_bytes(), kind) for route, (name, kind) in _ASSETS.items()}


class _Server(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, address, state: MonitorState, max_clients: int):
        if ":" in address[0]:
            self.address_family = socket.AF_INET6
        self.state = state
        self.assets = _load_assets()
        self.stopping = threading.Event()
        self.png: tuple[int, bytes] = (0, b"")
        self._png_lock = threading.Lock()
        self.slots = threading.BoundedSemaphore(max_clients)
        super().__init__(address, _Handler)

    def latest_png(self) -> bytes | None:
        """The latest frame's preview as a PNG, made once per frame (None: no frame yet)."""
        number, preview = self.state.preview()
        if preview is None:
            return None
        with self._png_lock:
            if self.png[0] != number or not self.png[1]:
                self.png = (number, encode_png(stretch(preview)))
            return self.png[1]

    def process_request_thread(self, request, client_address) -> None:
        """Serve one connection if a slot is free, else answer 503 at once."""
        if not self.slots.acquire(blocking=False):
            try:
                request.sendall(_BUSY)
            except OSError:
                pass
            self.shutdown_request(request)
            return
        try:
            super().process_request_thread(request, client_address)
        finally:
            self.slots.release()

    def handle_error(self, request, client_address) -> None:
        """A browser gone is nothing to say; another failure is one line, no traceback."""
        error = sys.exc_info()[1]
        if isinstance(error, (ConnectionError, TimeoutError)):
            return
        name = type(error).__name__ if error is not None else "error"
        print(f"monitor: a request failed: {name}: {error}", file=sys.stderr, flush=True)


class _Handler(BaseHTTPRequestHandler):
    server: _Server
    server_version = "donutguide-monitor"

    def log_message(self, format, *args) -> None:
        """Quiet: the guider's console is for the night, not for page loads."""

    def do_GET(self) -> None:
        allowed = self._host_allowed()
        if allowed is None:
            self._send(400, b"the Host header names no host\n", "text/plain; charset=utf-8")
            return
        if not allowed:
            self._send(
                421, b"this monitor answers to localhost only\n", "text/plain; charset=utf-8"
            )
            return
        url = urlsplit(self.path)
        routes = {
            "/api/status": self._status,
            "/api/frames": self._frames,
            "/api/frame.png": self._png,
            "/api/events": self._events,
        }
        try:
            if url.path in routes:
                routes[url.path](parse_qs(url.query))
            elif url.path in self.server.assets:
                body, kind = self.server.assets[url.path]
                self._send(200, body, kind)
            else:
                self._send(404, b"not found\n", "text/plain; charset=utf-8")
        except (BrokenPipeError, ConnectionResetError, TimeoutError):
            self.close_connection = True

    def _host_allowed(self) -> bool | None:
        """Whether the request's Host names this machine, when only it is listened to;
        None when it names no host at all (``[127.0.0.1]``, a bracket left open)."""
        try:
            host = urlsplit(f"//{self.headers.get('Host', '')}").hostname or ""
        except ValueError:
            return None
        if not is_loopback(self.server.server_address[0]):
            return True  # listening on a network: its names are the user's to choose
        return is_loopback(host)

    def _send(self, code: int, body: bytes, kind: str) -> None:
        self.send_response(code)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("Content-Security-Policy", _POLICY)
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        self.wfile.write(body)

    def _json(self, value, code: int = 200) -> None:
        body = json.dumps(value, allow_nan=False, separators=(",", ":")).encode()
        self._send(code, body, "application/json")

    def _since(self, query: dict[str, list[str]]) -> int | None:
        """The ``since`` frame number (query, else the stream's Last-Event-ID), or None
        after answering 400."""
        text = query.get("since", [self.headers.get("Last-Event-ID") or "0"])[-1]
        try:
            return max(int(text), 0)
        except ValueError:
            msg = f"since must be a whole number of frames (0 for all); received {text!r}"
            self._json({"error": msg}, 400)
            return None

    def _status(self, query) -> None:
        self._send(200, self.server.state.status_json(), "application/json")

    def _frames(self, query) -> None:
        since = self._since(query)
        if since is not None:
            frames, _ = self.server.state.frames_json(since)
            body = b'{"since":%d,"frames":%s}' % (since, frames)
            self._send(200, body, "application/json")

    def _png(self, query) -> None:
        png = self.server.latest_png()
        if png is None:
            self._send(404, b"no frame image yet\n", "text/plain; charset=utf-8")
            return
        self._send(200, png, "image/png")

    def _events(self, query) -> None:
        since = self._since(query)
        if since is None:
            return
        self.send_response(200)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.connection.settimeout(_WRITE_TIMEOUT)
        self.close_connection = True
        state, version, quiet = self.server.state, None, 0
        while not self.server.stopping.is_set():
            current = state.wait(version, timeout=1.0)
            if _closed(self.connection):
                return  # its place is free for the next browser at once
            if current == version:
                quiet += 1
                if quiet >= _KEEPALIVE:
                    self.wfile.write(b": still here\n\n")
                    quiet = 0
                continue
            frames, last = state.frames_json(since)
            message = b""
            if last != since:
                since = last
                message += _event("frames", frames, since)
            self.wfile.write(message + _event("status", state.status_json()))
            version, quiet = current, 0


def _closed(sock: socket.socket) -> bool:
    """Whether the other end of ``sock`` has closed it (or reset it)."""
    try:
        readable, _, _ = select.select([sock], [], [], 0)
        return bool(readable) and not sock.recv(1, socket.MSG_PEEK)
    except OSError:
        return True


def _event(name: str, data: bytes, event_id: int | None = None) -> bytes:
    """One server-sent event of JSON ``data``."""
    head = f"id: {event_id}\n" if event_id is not None else ""
    return f"{head}event: {name}\ndata: ".encode() + data + b"\n\n"


class MonitorServer:
    """Serves a `MonitorState` over HTTP on its own thread.

    Parameters
    ----------
    state : MonitorState
    host : str
        The address to listen on; 127.0.0.1 (this machine only) unless told.
    port : int
        The TCP port; 0 picks a free one (see `address`).
    max_clients : int
        Requests served at once (an event stream is one for as long as it lasts).
    """

    def __init__(
        self,
        state: MonitorState,
        *,
        host: str = "127.0.0.1",
        port: int = 8400,
        max_clients: int = 32,
    ):
        self.state = state
        self._server = _Server((host, port), state, max_clients)
        self._thread = threading.Thread(
            target=self._server.serve_forever, kwargs={"poll_interval": 0.2}, daemon=True
        )

    @property
    def address(self) -> tuple[str, int]:
        """(host, port) really listened on."""
        host, port = self._server.server_address[:2]
        return str(host), int(port)

    @property
    def url(self) -> str:
        host, port = self.address
        return f"http://[{host}]:{port}/" if ":" in host else f"http://{host}:{port}/"

    def start(self) -> MonitorServer:
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving: event streams end within a second, the port is released."""
        self._server.stopping.set()
        if self._thread.is_alive():
            self._server.shutdown()
            self._thread.join()
        self._server.server_close()

    def __enter__(self) -> MonitorServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
