"""``donutguide log export``: the SQLite guide log in other formats."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from donutguide.commands.checks import sqlite_log, writable_file
from donutguide.commands.common import fail
from donutguide.errors import InputError
from donutguide.guide.phd2 import export_phd2
from donutguide.guide.store import Store

__all__ = ["log_app"]

log_app = typer.Typer(help="Work with guide logs.", no_args_is_help=True, rich_markup_mode=None)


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
    scale_ok = plate_scale is None or 0 < plate_scale < math.inf
    length_ok = focal_length is None or 0 < focal_length < math.inf
    problems = [
        sqlite_log(log, ("runs", "frames")),
        writable_file(phd2, "--phd2"),
        None
        if scale_ok
        else f"--plate-scale {plate_scale}: expected a positive number of arcsec per pixel",
        None
        if length_ok
        else f"--focal-length {focal_length}: expected a positive number of millimetres",
    ]
    if any(problems):
        raise fail("\n".join(filter(None, problems)))
    store = Store(log)
    try:
        count = export_phd2(store, phd2, plate_scale=plate_scale, focal_length=focal_length)
    except InputError as error:
        raise fail(str(error)) from None
    finally:
        store.close()
    typer.echo(f"wrote {count} frames to {phd2}")
