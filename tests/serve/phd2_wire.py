"""Talking to a PHD2 event server over a raw socket, the way imaging programs do."""

from __future__ import annotations

import json
import socket
import time

__all__ = ["Wire", "call_once", "welcomed"]


class Wire:
    """One TCP connection: send request lines, read messages (events and answers)."""

    def __init__(self, port: int, host: str = "127.0.0.1", timeout: float = 10.0):
        self.sock = socket.create_connection((host, port), timeout=timeout)
        self.buffer = b""
        self.events: list[dict] = []

    def send(self, raw: bytes | str | dict) -> None:
        if isinstance(raw, dict):
            raw = json.dumps(raw) + "\r\n"
        self.sock.sendall(raw.encode() if isinstance(raw, str) else raw)

    def raw_line(self, timeout: float = 10.0) -> bytes:
        """The next line as sent (with its CRLF)."""
        deadline = time.monotonic() + timeout
        while b"\r\n" not in self.buffer:
            self.sock.settimeout(max(0.01, deadline - time.monotonic()))
            data = self.sock.recv(65536)
            if not data:
                raise ConnectionError("the server closed the connection")
            self.buffer += data
        line, self.buffer = self.buffer.split(b"\r\n", 1)
        return line + b"\r\n"

    def message(self, timeout: float = 10.0) -> dict | list:
        return json.loads(self.raw_line(timeout))

    def answer(self, timeout: float = 10.0) -> dict | list:
        """The next JSON-RPC answer; the events read past are kept in ``events``."""
        while True:
            message = self.message(timeout)
            if isinstance(message, list) or "jsonrpc" in message:
                return message
            self.events.append(message)

    def event(self, name: str, timeout: float = 10.0) -> dict:
        """The next event called ``name`` (earlier ones are kept in ``events``)."""
        seen = [e for e in self.events if e["Event"] == name]
        if seen:
            self.events.remove(seen[0])
            return seen[0]
        while True:
            message = self.message(timeout)
            if "Event" in message and message["Event"] == name:
                return message
            self.events.append(message)

    def caught_up(self) -> Wire:
        """Read the catch-up events (through ``AppState``) and forget them."""
        self.event("AppState")
        self.events.clear()
        return self

    def call(self, method: str, params=None, request_id=1) -> dict:
        request = {"method": method, "id": request_id}
        if params is not None:
            request["params"] = params
        self.send(request)
        return self.answer()

    def close(self) -> None:
        self.sock.close()


def call_once(port: int, method: str, params=None, request_id="1") -> dict:
    """N.I.N.A.'s way: a new connection for one call, reading past the catch-up events."""
    wire = Wire(port)
    try:
        return wire.call(method, params, request_id)
    finally:
        wire.close()


def welcomed(port: int, kept: list[socket.socket]) -> bool:
    """Connect one more client and keep it open (in ``kept``); whether the server told it
    the version within a few seconds (False: it accepted no more)."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=10)
    sock.settimeout(3.0)
    kept.append(sock)
    try:
        return b'"Version"' in sock.recv(4096)
    except TimeoutError:
        return False
