"""``donutguide monitor RUN``: a finished run's log served as the live monitor page."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from donutguide.commands.common import fail
from donutguide.commands.observatory import stop_on_signals
from donutguide.errors import InputError
from donutguide.serve.monitor import MonitorServer, replay

__all__ = ["Host", "monitor"]

Host = Annotated[
    str,
    typer.Option(help="Address to listen on: 127.0.0.1 is this machine only; 0.0.0.0 the LAN."),
]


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
        raise fail(f"cannot listen on {host}:{port}: {error.strerror or error}") from None
    stop = stop_on_signals()
    status = state.status()
    with server:
        typer.echo(
            f"monitor: {status['frames']} frames ({status['refused']} refused) of "
            f"{state.title} at {server.url} (Ctrl-C to stop)"
        )
        stop.wait()
