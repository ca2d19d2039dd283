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
(DNS rebinding) is refused with a 421 instead of reading the night.
"""

from __future__ import annotations

import ipaddress
import json
import socket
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

    def __init__(self, address, state: MonitorState):
        if ":" in address[0]:
            self.address_family = socket.AF_INET6
        self.state = state
        self.assets = _load_assets()
        self.stopping = threading.Event()
        self.png: tuple[int, bytes] = (0, b"")
        super().__init__(address, _Handler)


class _Handler(BaseHTTPRequestHandler):
    server: _Server
    server_version = "donutguide-monitor"

    def log_message(self, format, *args) -> None:
        """Quiet: the guider's console is for the night, not for page loads."""

    def do_GET(self) -> None:
        if not self._host_allowed():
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

    def _host_allowed(self) -> bool:
        """Whether the request's Host names this machine, when only it is listened to."""
        if not is_loopback(self.server.server_address[0]):
            return True  # listening on a network: its names are the user's to choose
        return is_loopback(urlsplit(f"//{self.headers.get('Host', '')}").hostname or "")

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
        self._json(self.server.state.status())

    def _frames(self, query) -> None:
        since = self._since(query)
        if since is not None:
            self._json({"since": since, "frames": self.server.state.frames_since(since)})

    def _png(self, query) -> None:
        number, preview = self.server.state.preview()
        if preview is None:
            self._send(404, b"no frame image yet\n", "text/plain; charset=utf-8")
            return
        cached_number, cached = self.server.png
        if cached_number != number or not cached:
            cached = encode_png(stretch(preview))
            self.server.png = (number, cached)
        self._send(200, cached, "image/png")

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
            if current == version:
                quiet += 1
                if quiet >= _KEEPALIVE:
                    self.wfile.write(b": still here\n\n")
                    quiet = 0
                continue
            frames = state.frames_since(since)
            message = b""
            if frames:
                since = frames[-1]["i"]
                message += _event("frames", frames, since)
            self.wfile.write(message + _event("status", state.status()))
            version, quiet = current, 0


def _event(name: str, value, event_id: int | None = None) -> bytes:
    data = json.dumps(value, allow_nan=False, separators=(",", ":"))
    head = f"id: {event_id}\n" if event_id is not None else ""
    return f"{head}event: {name}\ndata: {data}\n\n".encode()


class MonitorServer:
    """Serves a `MonitorState` over HTTP on its own thread.

    Parameters
    ----------
    state : MonitorState
    host : str
        The address to listen on; 127.0.0.1 (this machine only) unless told.
    port : int
        The TCP port; 0 picks a free one (see `address`).
    """

    def __init__(self, state: MonitorState, *, host: str = "127.0.0.1", port: int = 8400):
        self.state = state
        self._server = _Server((host, port), state)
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
