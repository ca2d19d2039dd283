"""Checks of command-line options made before a command does any work.

Each returns a problem, one sentence naming the option, the value received and what is
expected, or None when the value can be used; a command collects them and exits with
status 2 (`donutguide.commands.common.fail`) before reading a single frame.
"""

from __future__ import annotations

import re
import sqlite3
import tempfile
from pathlib import Path

__all__ = [
    "existing_folder",
    "existing_inputs",
    "scheduler_address",
    "sqlite_log",
    "whole_number",
    "writable_file",
    "writable_folder",
]

_SCHEDULER = re.compile(r"(tcp|tls|ucx|ws|wss)://[^\s/:]+(:\d{1,5})?")


def _not_writable(folder: Path, option: str, path: Path) -> str | None:
    """The problem when no file can be created in existing ``folder``, or None."""
    try:
        with tempfile.TemporaryFile(dir=folder):
            return None
    except OSError as error:
        return f"{option} {path}: no file can be written in {folder} ({error.strerror or error})"


def writable_file(path: Path, option: str, suffixes: tuple[str, ...] = ()) -> str | None:
    """The problem with writing a file at ``path`` given as ``option``, or None."""
    if suffixes and path.suffix.lower() not in suffixes:
        head, last = suffixes[:-1], suffixes[-1]
        endings = f"{', '.join(head)} or {last}" if head else last
        return f"{option} {path}: expected a file name ending in {endings}"
    if path.is_dir():
        return f"{option} {path} is a folder; expected a file name"
    if not path.parent.is_dir():
        return f"{option} {path}: the folder {path.parent} does not exist; create it first"
    return _not_writable(path.parent, option, path)


def writable_folder(path: Path, option: str) -> str | None:
    """The problem with writing files into folder ``path`` (made if needed), or None."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        return f"{option} {path} is a file; expected a folder"
    except OSError as error:
        return f"{option} {path}: the folder cannot be made ({error.strerror or error})"
    return _not_writable(path, option, path)


def existing_folder(path: Path, option: str) -> str | None:
    """The problem with reading folder ``path``, or None when it is a folder."""
    if path.is_dir():
        return None
    told = "is a file" if path.exists() else "does not exist"
    return f"{option} {path} {told}; expected a folder"


def existing_inputs(inputs: list[str]) -> str | None:
    """The problem with input files, folders or globs: a name that is none of them."""
    missing = [
        item for item in inputs if not any(c in item for c in "*?[") and not Path(item).exists()
    ]
    if not missing:
        return None
    names = ", ".join(missing[:3]) + (f" and {len(missing) - 3} more" if len(missing) > 3 else "")
    return f"no such file or folder: {names}; expected FITS files, folders or globs"


def whole_number(value: int | None, option: str, low: int, high: int | None = None) -> str | None:
    """The problem with a whole-number option outside ``low..high``, or None."""
    if value is None or (value >= low and (high is None or value <= high)):
        return None
    expected = f"from {low} to {high}" if high is not None else f"of at least {low}"
    return f"{option} {value}: expected a whole number {expected}"


def scheduler_address(address: str | None) -> str | None:
    """The problem with a Dask scheduler address, or None."""
    if address is None or _SCHEDULER.fullmatch(address):
        return None
    return f"--scheduler {address}: expected a Dask scheduler address such as tcp://HOST:8786"


def sqlite_log(path: Path, tables: tuple[str, ...]) -> str | None:
    """The problem with reading ``path`` as a guide log holding ``tables``, or None."""
    if not path.is_file():
        return f"no such log file: {path}; expected the guide.sqlite of a run"
    with open(path, "rb") as handle:
        start = handle.read(16)
    if start != b"SQLite format 3\x00":
        return f"{path} is not a guide log: expected the SQLite guide.sqlite of a run"
    try:
        connection = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
        try:
            names = {row[0] for row in connection.execute("SELECT name FROM sqlite_master")}
        finally:
            connection.close()
    except sqlite3.Error as error:
        return f"{path} cannot be read as a guide log ({error})"
    if not set(tables) <= names:
        return f"{path} is an SQLite file but not a guide log: it has no table {tables[0]}"
    return None
