"""``donutguide log export``: the SQLite guide log in other formats."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from donutguide.guide.phd2 import export_phd2
from donutguide.guide.store import Store

__all__ = ["log_app"]

log_app = typer.Typer(help="Work with guide logs.", no_args_is_help=True)


@log_app.command("export")
def export(
    log: Annotated[Path, typer.Argument(help="The guide.sqlite log of a run.")],
    phd2: Annotated[Path, typer.Option("--phd2", help="Write a PHD2 guide log here.")],
    plate_scale: Annotated[float, typer.Option(help="Arcsec per pixel, for the header.")] = 1.0,
) -> None:
    """Export a run's log (for now in PHD2's guide-log format)."""
    if not log.is_file():
        typer.echo(f"error: no such log file: {log}", err=True)
        raise typer.Exit(2)
    count = export_phd2(Store(log), phd2, plate_scale)
    typer.echo(f"wrote {count} frames to {phd2}")
