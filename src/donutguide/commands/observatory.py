"""From an ``observatory.toml`` to the real parts: the mount, the watched folder, the log."""

from __future__ import annotations

import signal
import threading
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer

from donutguide.commands.common import fail
from donutguide.commands.files import check_files
from donutguide.config import Config, ConfigError, load_config
from donutguide.errors import DonutguideError, DonutguideWarning
from donutguide.mounts import AlpacaMount, DryRunMount, IndiMount, Mount, ReconnectingMount
from donutguide.sources.folder import FolderSource

__all__ = [
    "ConfigPath",
    "Watch",
    "connect_mount",
    "folder_source",
    "open_config",
    "open_mount",
    "say",
    "stop_on_signals",
]


def open_config(path: Path) -> Config:
    """The configuration, or exit 2 with its one message."""
    try:
        config = load_config(path)
        check_files(config)
    except ConfigError as error:
        raise fail(str(error)) from None
    return config


ConfigPath = Annotated[
    Path, typer.Option("--config", "-c", help="The observatory.toml (see `config init`).")
]
Watch = Annotated[
    Path | None,
    typer.Option(help="Folder the camera software saves frames into (default: run.watch)."),
]


def say(message: str) -> None:
    """One line of the night, with the time."""
    typer.echo(f"{time.strftime('%H:%M:%S')}  {message}")


def connect_mount(config: Config, on_event: Callable[[str], None] = say) -> Mount:
    """The configured backend, connected; its warnings (parked...) go to ``on_event``.

    Raises
    ------
    MountError
        When it cannot be reached or cannot be pulse-guided.
    """
    mount = config.mount
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DonutguideWarning)
        if mount.backend == "indi":
            backend = IndiMount(mount.address, str(mount.device), timeout=mount.timeout)
        elif mount.backend == "alpaca":
            backend = AlpacaMount(mount.address, int(mount.device), timeout=mount.timeout)
        else:
            backend = DryRunMount(rates=mount.guide_rates or (0.5, 0.5))
        backend.connect()
    for warning in caught:
        on_event(str(warning.message))
    return backend


def open_mount(config: Config, on_event: Callable[[str], None]) -> ReconnectingMount:
    """The configured mount, reconnecting after failures; told ``on_event`` of them.

    A mount that cannot be reached at start is reported, and tried again later.
    """
    mount = ReconnectingMount(lambda: connect_mount(config, on_event), on_event=on_event)
    mount.start()
    return mount


def folder_source(config: Config, watch: Path | None, done=None) -> FolderSource:
    """The watched folder: ``--watch``, else ``run.watch``; exit 2 when neither is usable."""
    folder = watch or config.run.watch
    if folder is None:
        raise fail(f"{config.source}: no folder to watch: give --watch DIR or set run.watch")
    try:
        return FolderSource(
            folder,
            keywords=config.keywords,
            give_up=config.run.give_up,
            settle=config.run.file_settle,
            done=done,
        )
    except DonutguideError as error:
        raise fail(str(error)) from None


def stop_on_signals() -> threading.Event:
    """An event set by Ctrl-C, SIGTERM, SIGHUP (the terminal closed) or SIGQUIT, so that
    the night ends cleanly: the summary said, the logs closed."""
    stop = threading.Event()
    for number in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT):
        signal.signal(number, lambda *_: stop.set())
    return stop
