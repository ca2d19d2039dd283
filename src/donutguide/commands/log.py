"""``donutguide log export``: the SQLite guide log in other formats."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from donutguide.errors import InputError
from donutguide.guide.phd2 import export_phd2
from donutguide.guide.store import Store

__all__ = ["log_app"]

log_app = typer.Typer(help="Work with guide logs.", no_args_is_help=True)


@log_app.command("export")
def export(
    log: Annotated[Path, typer.Argument(help="The guide.sqlite log of a run.")],
    phd2: Annotated[Path, typer.Option("--phd2", help="Write a PHD2 guide log here.")],
    plate_scale: Annotated[
        float | None,
        typer.Option(help="Arcsec per pixel, when the run did not record it (or to replace it)."),
    ] = None,
    focal_length: Annotated[
        float | None, typer.Option(help="Focal length (mm), when the run did not record it.")
    ] = None,
) -> None:
    """Export a run's log in PHD2's guide-log format (PHD2 Log Viewer reads it)."""
    if not log.is_file():
        typer.echo(f"error: no such log file: {log}", err=True)
        raise typer.Exit(2)
    store = Store(log)
    try:
        count = export_phd2(store, phd2, plate_scale=plate_scale, focal_length=focal_length)
    except InputError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None
    finally:
        store.close()
    typer.echo(f"wrote {count} frames to {phd2}")
