"""``donutguide measure``: shifts of frames against a reference, as a table or JSON."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from donutguide.commands.common import Border, Hdu, Mask, Region, Trim, geometry
from donutguide.errors import InputError
from donutguide.reference import Reference

__all__ = ["measure"]


def _row(path: Path, reference: Reference) -> dict:
    try:
        shift = reference.measure(path)
    except InputError as error:
        return {"file": str(path), "x": math.nan, "y": math.nan, "ok": False, "reason": str(error)}
    return {"file": str(path), **shift.as_dict()}


def _json_value(value):
    return None if isinstance(value, float) and not math.isfinite(value) else value


def _number(value: float) -> str:
    return f"{value:+.3f}" if math.isfinite(value) else "—"


def _print_table(rows: list[dict]) -> None:
    table = Table(title="Star motion relative to the reference (pixels)")
    for name in ("file", "x", "y", "ok", "reason"):
        table.add_column(name, justify="right" if name in "xy" else "left", overflow="fold")
    for row in rows:
        table.add_row(
            row["file"],
            f"{row['x']:+.3f}",
            f"{row['y']:+.3f}",
            "yes" if row["ok"] else "no",
            row["reason"],
        )
    Console().print(table)


def measure(
    reference: Annotated[Path, typer.Argument(help="Reference frame (FITS).")],
    frames: Annotated[list[Path], typer.Argument(help="Frames to measure (FITS).")],
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
    border: Border = 0,
    region: Region = None,
    mask: Mask = None,
    hdu: Hdu = None,
    trim: Trim = True,
) -> None:
    """Measure how far the stars moved in each FRAME relative to REFERENCE.

    x is along columns and y along rows; positive means the stars moved to
    higher pixel numbers. The guide correction is the opposite. Exit status:
    0 when every frame was measured and trusted, 1 when some were not, 2 when
    the reference or an option cannot be used.
    """
    try:
        ref = Reference(reference, **geometry(border, region, mask, hdu, trim))
    except InputError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from error
    rows = [_row(path, ref) for path in frames]
    if as_json:
        clean = [{key: _json_value(value) for key, value in row.items()} for row in rows]
        typer.echo(json.dumps({"reference": str(reference), "frames": clean}, indent=2))
    else:
        _print_table(rows)
    if not all(row["ok"] for row in rows):
        raise typer.Exit(1)
