"""`load_config`: read ``observatory.toml`` from disk and check it."""

from __future__ import annotations

import sys
from pathlib import Path

from donutguide.config.error import ConfigError
from donutguide.config.files import read_small_file
from donutguide.config.model import Config

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["load_config"]


def load_config(path: str | Path) -> Config:
    """Read and check an observatory configuration file.

    Raises
    ------
    ConfigError
        When the file is missing, is not TOML, or any key is unknown or not allowed;
        the message names the file, each ``table.key``, its value and what is allowed.
    """
    path = Path(path)
    source = str(path)
    try:
        data = tomllib.loads(read_small_file(path).decode("utf-8"))
    except FileNotFoundError as error:
        raise ConfigError(source, ["no such file; `donutguide config init` writes one"]) from error
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(source, [f"not valid TOML: {error}"]) from error
    except UnicodeDecodeError as error:
        raise ConfigError(source, [f"not valid TOML: not UTF-8 text ({error.reason})"]) from error
    except RecursionError as error:
        raise ConfigError(source, ["not usable TOML: tables or arrays nested too deep"]) from error
    except ValueError as error:
        raise ConfigError(source, [f"cannot be read: it {error}"]) from error
    except OSError as error:
        raise ConfigError(source, [f"cannot be read: {error.strerror or error}"]) from error
    return Config.from_dict(data, source, path.parent)
