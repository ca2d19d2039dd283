"""``donutguide monitor RUN``: a finished run's log served as the live monitor page."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated

import typer

from donutguide.commands.common import fail
from donutguide.commands.observatory import say, stop_on_signals
from donutguide.config import Config
from donutguide.errors import InputError
from donutguide.guide.events import Alert, EventBus
from donutguide.serve.monitor import Monitor, MonitorServer, replay
from donutguide.serve.monitor.server import is_loopback

__all__ = ["Host", "MonitorPort", "monitor", "serving_monitor"]

Host = Annotated[
    str,
    typer.Option(help="Address to listen on: 127.0.0.1 is this machine only; 0.0.0.0 the LAN."),
]
MonitorPort = Annotated[
    int | None,
    typer.Option(
        "--monitor-port",
        min=0,
        max=65535,
        help="Port of the web monitor (default: run.monitor_port, 8400; 0: none).",
    ),
]


@contextlib.contextmanager
def serving_monitor(
    bus: EventBus, config: Config, port: int | None = None, host: str | None = None
) -> Iterator[Monitor | None]:
    """The web monitor of a guide run while the block runs, or None when its port is 0.

    ``port`` and ``host`` (the command's options) override the configuration's
    ``run.monitor_port`` and ``run.monitor_host``. A port that cannot be listened
    on ends the command when ``port`` asked for it; otherwise (the configuration's
    or the default port, another guider has it) it is warned of, on the console
    and in the log (an `Alert` on ``bus``), and the night is guided without the
    page: the guiding matters more than its view.
    """
    asked, port = port is not None, config.run.monitor_port if port is None else port
    host = host or config.run.monitor_host
    if port == 0:
        yield None
        return
    try:
        live = Monitor(
            bus,
            host=host,
            port=port,
            title=str(config.run.folder),
            plate_scale=config.camera.plate_scale,
        )
    except OSError as error:
        message = (
            f"the monitor cannot listen on {host}:{port}: {error.strerror or error} (is "
            "another guider running? choose another --monitor-port, or 0 for none)"
        )
        if asked:
            raise fail(message) from None
        say(f"warning: {message}; guiding on without it")
        bus.publish(Alert(f"{message}; guiding on without it", level="warning"))
        yield None
        return
    if not is_loopback(host):
        say(
            f"warning: the web monitor listens on {live.url}, reachable from other computers "
            "(it shows the night and moves nothing)"
        )
    with live:
        say(f"monitor: {live.url}")
        yield live


def monitor(
    run: Annotated[Path, typer.Argument(help="A run folder or its guide.sqlite log.")],
    port: Annotated[int, typer.Option(help="TCP port of the page (0: any free port).")] = 8400,
    host: Host = "127.0.0.1",
    run_id: Annotated[
        int | None, typer.Option("--run-id", help="Which run of the log (default: the last).")
    ] = None,
    plate_scale: Annotated[
        float | None, typer.Option(help="Arcsec per pixel, to show arcseconds.")
    ] = None,
) -> None:
    """Serve a run's guide log as the monitor's web page, to look back at a night."""
    if plate_scale is not None and not plate_scale > 0:
        raise fail(
            f"--plate-scale must be a positive number of arcsec per pixel; got {plate_scale}"
        )
    try:
        state = replay(run, run=run_id, plate_scale=plate_scale)
    except InputError as error:
        raise fail(str(error)) from None
    try:
        server = MonitorServer(state, host=host, port=port)
    except OSError as error:
        raise fail(
            f"the monitor cannot listen on {host}:{port}: {error.strerror or error}; "
            "choose another with --port"
        ) from None
    stop = stop_on_signals()
    status = state.status()
    with server:
        typer.echo(
            f"monitor: {status['frames']} frames ({status['refused']} refused) of "
            f"{state.title} at {server.url} (Ctrl-C to stop)"
        )
        stop.wait()
