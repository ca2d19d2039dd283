"""Setting keys in an existing ``observatory.toml``, keeping its comments and layout.

A key already set (``name = value`` in its table) has its value replaced on that line,
with any comment after it kept; a key not set is added at the end of its table (a
commented-out example of it stays where it is); a missing table is added at the end.
The new text is checked as a whole (`Config.from_dict`) before the file is replaced.
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
from pathlib import Path

from donutguide.config.checks import show
from donutguide.config.error import ConfigError
from donutguide.config.files import read_small_file
from donutguide.config.model import Config

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["set_keys", "set_keys_in_file"]

_TABLE = re.compile(r"^\s*\[([A-Za-z0-9_.-]+)\]\s*(#.*)?$")


def _key_line(line: str, name: str) -> re.Match | None:
    return re.match(rf"^(\s*{re.escape(name)}\s*=\s*)([^#]*?)(\s*#.*)?$", line)


def _table_bounds(lines: list[str], table: str) -> tuple[int, int] | None:
    """First line after the ``[table]`` header and the line where the table ends."""
    start = None
    for k, line in enumerate(lines):
        found = _TABLE.match(line)
        if found and start is not None:
            return start, k
        if found and found.group(1) == table:
            start = k + 1
    return None if start is None else (start, len(lines))


def set_keys(text: str, values: dict[str, dict]) -> str:
    """``text`` with each ``values[table][key]`` set (see the module's note)."""
    lines = text.splitlines()
    for table, keys in values.items():
        for name, value in keys.items():
            bounds = _table_bounds(lines, table)
            if bounds is None:
                lines += ["", f"[{table}]", f"{name} = {show(value)}"]
                continue
            start, end = bounds
            for k in range(start, end):
                found = _key_line(lines[k], name)
                if found:
                    lines[k] = f"{found.group(1)}{show(value)}{found.group(3) or ''}"
                    break
            else:
                last = end
                while last > start and not lines[last - 1].strip():
                    last -= 1
                lines.insert(last, f"{name} = {show(value)}")
    return "\n".join(lines) + "\n"


def set_keys_in_file(path: str | Path, values: dict[str, dict]) -> str:
    """Set ``values`` in the configuration file ``path``; return the new text.

    Raises
    ------
    ConfigError
        When the file cannot be read, is not valid TOML, or would not be a valid
        configuration afterwards (it is then left as it was).
    """
    path = Path(path)
    try:
        text = read_small_file(path).decode("utf-8")
    except FileNotFoundError as error:
        raise ConfigError(
            str(path), ["no such file; `donutguide config init` writes one"]
        ) from error
    except (OSError, ValueError, UnicodeDecodeError) as error:
        raise ConfigError(str(path), [f"cannot be read: {error}"]) from error
    new = set_keys(text, values)
    try:
        Config.from_dict(tomllib.loads(new), str(path), path.parent)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(str(path), [f"not valid TOML: {error}"]) from error
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(new)
        os.replace(temporary, path)
    except OSError as error:
        Path(temporary).unlink(missing_ok=True)
        raise ConfigError(str(path), [f"cannot be written: {error.strerror or error}"]) from error
    return new
