"""``donutguide log export``: the SQLite guide log in other formats."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from donutguide.commands.checks import sqlite_log, writable_file
from donutguide.commands.common import fail
from donutguide.guide.phd2 import export_phd2
from donutguide.guide.store import Store

__all__ = ["log_app"]

log_app = typer.Typer(help="Work with guide logs.", no_args_is_help=True, rich_markup_mode=None)


@log_app.command("export")
def export(
    log: Annotated[Path, typer.Argument(help="The guide.sqlite log of a run.")],
    phd2: Annotated[Path, typer.Option("--phd2", help="Write a PHD2 guide log here.")],
    plate_scale: Annotated[float, typer.Option(help="Arcsec per pixel, for the header.")] = 1.0,
) -> None:
    """Export a run's log (for now in PHD2's guide-log format)."""
    problems = [
        sqlite_log(log, ("runs", "frames")),
        writable_file(phd2, "--phd2"),
        None
        if 0 < plate_scale < math.inf
        else f"--plate-scale {plate_scale}: expected a positive number of arcsec per pixel",
    ]
    if any(problems):
        raise fail("\n".join(filter(None, problems)))
    count = export_phd2(Store(log), phd2, plate_scale)
    typer.echo(f"wrote {count} frames to {phd2}")
