"""Checking one value of ``observatory.toml``: a `Key` turns the value read into the value kept.

Each factory here (`number`, `pair`, `choice`, `path`, `address`...) returns a `Key` whose
check raises `Bad` with the words that follow the value in a problem (``is a string``),
and whose ``expected`` says what is allowed (``a number > 0``). `show` writes a value as
TOML does, so that a problem quotes what the user wrote.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from donutguide.errors import InputError
from donutguide.io.sections import parse_section

__all__ = [
    "ANY",
    "NONNEGATIVE",
    "OMIT",
    "POSITIVE",
    "Bad",
    "Bound",
    "Key",
    "address",
    "boolean",
    "camera_source",
    "choice",
    "device",
    "host",
    "integer",
    "keyword",
    "kind",
    "number",
    "optional",
    "pair",
    "path",
    "pixel",
    "section",
    "show",
    "text",
]


class Bad(Exception):
    """A value its key does not allow; the text says how (``is a string``)."""


OMIT = object()  # a key the template leaves out (shown commented, with an example)


@dataclass(frozen=True)
class Key:
    """One key: its check, what it allows, and how the template writes it."""

    check: Callable[[Any], Any]  # value as read -> value as kept; raises Bad
    expected: str
    what: str = ""
    default: Any = OMIT  # as the template writes it
    example: str = ""

    def about(self, what: str, default: Any = OMIT, example: str = "") -> Key:
        """The same check, with the template's comment, default and example."""
        return dataclasses.replace(self, what=what, default=default, example=example)


@dataclass(frozen=True)
class Bound:
    """A range a number must lie in, and how ``expected`` says it (``> 0``)."""

    text: str
    test: Callable[[float], bool]


ANY = Bound("", lambda v: True)
POSITIVE = Bound("> 0", lambda v: v > 0)
NONNEGATIVE = Bound(">= 0", lambda v: v >= 0)


def kind(value) -> str:
    """What a TOML value is, in words (``a string``)."""
    if isinstance(value, bool):
        return "a boolean"
    for kinds, name in ((int | float, "a number"), (str, "a string"), (list, "a list")):
        if isinstance(value, kinds):
            return name
    return "a table" if isinstance(value, dict) else "a date or time"


_LONGEST_SHOWN = 80


def show(value) -> str:
    """A value as TOML writes it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str) and len(value) > _LONGEST_SHOWN:
        return json.dumps(value[: _LONGEST_SHOWN // 2], ensure_ascii=False)[:-1] + (
            f'…" ({len(value)} characters)'
        )
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(show(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {show(v)}" for k, v in value.items()) + "}"
    return str(value)


# -- numbers ----------------------------------------------------------------------------------


def _real(value, bound: Bound) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise Bad(f"is {kind(value)}")
    if not math.isfinite(value) or not bound.test(value):
        raise Bad("is out of range")
    return float(value)


def _whole(value, bound: Bound) -> int:
    if isinstance(value, float) and not isinstance(value, bool):
        raise Bad("is not a whole number")
    return int(_real(value, bound))


def _pairs(value, bound: Bound, empty: bool) -> tuple[float, float] | None:
    if not isinstance(value, list):
        raise Bad(f"is {kind(value)}")
    if empty and not value:
        return None
    if len(value) != 2:
        raise Bad(f"has {len(value)} value" + ("" if len(value) == 1 else "s"))
    ra, dec = (_real(v, bound) for v in value)
    return ra, dec


def pixel() -> Key:
    """A pixel ``[x, y]`` of the frame (0-based, numpy's axes), or ``[]`` for None."""
    return Key(lambda v: _pairs(v, ANY, True), "[] or a pixel [x, y] of the frame (0-based)")


def number(bound: Bound = ANY) -> Key:
    """A finite number (an integer is taken as a float) within ``bound``."""
    return Key(lambda v: _real(v, bound), f"a number {bound.text}".strip())


def integer(bound: Bound = ANY) -> Key:
    """A whole number within ``bound``."""
    return Key(lambda v: _whole(v, bound), f"a whole number {bound.text}".strip())


def optional(bound: Bound = ANY) -> Key:
    """A number within ``bound``, or false for None."""
    expected = f"a number {bound.text}".strip() + ", or false for none"
    return Key(lambda v: None if v is False else _real(v, bound), expected)


def pair(bound: Bound = ANY, *, empty: bool = False) -> Key:
    """Two numbers ``[ra, dec]`` within ``bound``; with ``empty``, ``[]`` gives None."""
    expected = f"a pair [ra, dec] of numbers {bound.text}".strip()
    return Key(lambda v: _pairs(v, bound, empty), "[] or " + expected if empty else expected)


# -- everything else --------------------------------------------------------------------------


def boolean() -> Key:
    """True or false (not 0 or 1)."""

    def check(value):
        if not isinstance(value, bool):
            raise Bad(f"is {kind(value)}")
        return value

    return Key(check, "true or false")


def _text(value) -> str:
    if not isinstance(value, str):
        raise Bad(f"is {kind(value)}")
    return value


def text() -> Key:
    """Any string."""
    return Key(_text, "a string")


def _host(value) -> str:
    value = _text(value)
    if not value.strip() or any(c.isspace() for c in value):
        raise Bad("is not an address" if value.strip() else "is empty")
    return value


def host() -> Key:
    """An address to listen on (``127.0.0.1``, ``0.0.0.0``, ``::1``), never empty."""
    return Key(_host, "127.0.0.1 (this machine only), 0.0.0.0 (every interface) or an address")


def choice(options: tuple, names: str = "") -> Key:
    """One of ``options`` (of the same type), suggesting the closest; ``names`` says them."""

    def check(value):
        if not any(value == o and type(value) is type(o) for o in options):
            close = difflib.get_close_matches(str(value), [str(o) for o in options], 1)
            raise Bad("is not allowed" + (f" (did you mean {show(close[0])}?)" if close else ""))
        return value

    shown = [show(o) for o in options]
    return Key(check, names or f"one of {', '.join(shown[:-1])} or {shown[-1]}")


def path(*, empty: bool = True) -> Key:
    """A path (``~`` expanded); with ``empty``, ``""`` gives None."""

    def check(value):
        if _text(value).strip() == "":
            if empty:
                return None
            raise Bad("is empty")
        return Path(value).expanduser()

    return Key(check, 'a path, or "" for none' if empty else "a path")


def _keyword(value) -> str:
    name = _text(value).strip().upper()
    if not 1 <= len(name) <= 8:
        raise Bad("is not 1 to 8 characters long")
    if not all(c.isascii() and (c.isalnum() or c in "-_") for c in name):
        raise Bad("has characters other than A-Z 0-9 - _")
    return name


def keyword() -> Key:
    """A FITS header keyword, kept in upper case."""
    return Key(_keyword, "a FITS keyword (1 to 8 of A-Z 0-9 - _)")


def _section(value) -> str | None:
    if _text(value).strip() == "":
        return None
    try:
        parse_section(value)
    except InputError as error:
        raise Bad("is not a FITS section of pixels counted from 1") from error
    return value.strip()


def section() -> Key:
    """A FITS section of pixels, ``"[x1:x2,y1:y2]"``; ``""`` gives None."""
    return Key(_section, 'a FITS section "[x1:x2,y1:y2]", or ""')


def _address(value) -> str | None:
    given = _text(value).strip()
    if given == "":
        return None
    if given.startswith("unix:"):
        if len(given) == len("unix:"):
            raise Bad("names no socket file")
        return given
    host, colon, port = given.rpartition(":")
    if not colon or not host.strip("[]") or any(c.isspace() or c in "/@" for c in host):
        raise Bad("is not host:port")
    _host_name(host.strip("[]"))
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise Bad(f"has port {show(port)}")
    return given


def _host_name(host: str) -> None:
    """Raise `Bad` for a host name no resolver takes: over 253 characters, a label over 63."""
    if len(host) > 253:
        raise Bad(f"has a host name of {len(host)} characters (at most 253)")
    longest = max(host.split("."), key=len)
    if len(longest) > 63 and ":" not in host:
        raise Bad(f"has a part of {len(longest)} characters between dots (at most 63)")


def address() -> Key:
    """``host:port`` (``[::1]:7624`` for IPv6) or ``unix:/path``; ``""`` gives None."""
    return Key(_address, "host:port with a port from 1 to 65535 (or unix:/path for indi)")


def _device(value) -> str | int:
    if isinstance(value, int) and not isinstance(value, bool):
        return _whole(value, NONNEGATIVE)
    return _text(value)


def device() -> Key:
    """A device name (INDI) or a device number (Alpaca)."""
    return Key(_device, "a name, or a whole number >= 0 for alpaca")


def _camera_source(value) -> str:
    from donutguide.errors import InputError
    from donutguide.sources.camera_spec import parse_camera

    value = _text(value)
    if value:
        try:
            parse_camera(value)
        except InputError as error:
            problem = str(error).removeprefix(f"camera {value!r} ").partition("; expected")[0]
            raise Bad(problem) from None
    return value


def camera_source() -> Key:
    """A guide camera, ``indi:DEVICE@HOST:PORT`` or ``alpaca:HOST:PORT/N``; ``""``: none."""
    return Key(_camera_source, '"indi:DEVICE@HOST:PORT" or "alpaca:HOST:PORT/N"')
