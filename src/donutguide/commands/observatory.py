"""From an ``observatory.toml`` to the real parts: the mount, the watched folder, the log."""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable
from pathlib import Path

import typer

from donutguide.config import Config, ConfigError, load_config
from donutguide.errors import DonutguideError
from donutguide.mounts import AlpacaMount, DryRunMount, IndiMount, Mount, ReconnectingMount
from donutguide.sources.folder import FolderSource

__all__ = ["fail", "folder_source", "open_config", "open_mount", "stop_on_signals"]


def fail(message: str) -> typer.Exit:
    """Print ``error: message`` and return the exit (status 2) to raise."""
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(2)


def open_config(path: Path) -> Config:
    """The configuration, or exit 2 with its one message."""
    try:
        config = load_config(path)
        config.check_files()
    except ConfigError as error:
        raise fail(str(error)) from None
    return config


def _backend(config: Config) -> Mount:
    mount = config.mount
    if mount.backend == "indi":
        return IndiMount(mount.address, str(mount.device), timeout=mount.timeout).connect()
    if mount.backend == "alpaca":
        return AlpacaMount(mount.address, int(mount.device), timeout=mount.timeout).connect()
    return DryRunMount(rates=mount.guide_rates or (0.5, 0.5))


def open_mount(config: Config, on_event: Callable[[str], None]) -> ReconnectingMount:
    """The configured mount, reconnecting after failures; told ``on_event`` of them.

    A mount that cannot be reached at start is reported, and tried again later.
    """
    mount = ReconnectingMount(lambda: _backend(config), on_event=on_event)
    mount.start()
    return mount


def folder_source(config: Config, watch: Path | None, done=None) -> FolderSource:
    """The watched folder: ``--watch``, else ``run.watch``; exit 2 when neither is usable."""
    folder = watch or config.run.watch
    if folder is None:
        raise fail(f"{config.source}: no folder to watch: give --watch DIR or set run.watch")
    keywords = config.keywords
    try:
        return FolderSource(
            folder,
            keywords={
                "image_type": keywords.image_type,
                "date": keywords.date,
                "exposure": keywords.exposure,
            },
            give_up=config.run.give_up,
            done=done,
        )
    except DonutguideError as error:
        raise fail(str(error)) from None


def stop_on_signals() -> threading.Event:
    """An event set by Ctrl-C or SIGTERM, so that the night ends cleanly."""
    stop = threading.Event()
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, lambda *_: stop.set())
    return stop
