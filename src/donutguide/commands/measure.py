"""``donutguide measure``: shifts of frames against a reference, as a table or JSON."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Annotated

import typer

from donutguide.align.series import discover
from donutguide.commands.common import (
    Border,
    Hdu,
    Mask,
    Refine,
    Region,
    Trim,
    fail,
    geometry,
    refine_problem,
)
from donutguide.commands.tables import Column, print_table
from donutguide.errors import InputError
from donutguide.reference import Reference

__all__ = ["measure"]


def _row(path: Path, reference: Reference) -> dict:
    try:
        shift = reference.measure(path)
    except InputError as error:
        nan = math.nan
        return {"file": str(path), "x": nan, "y": nan, "sigma_x": nan, "sigma_y": nan} | {
            "ok": False,
            "reason": str(error),
        }
    return {"file": str(path), **shift.as_dict()}


def _json_value(value):
    return None if isinstance(value, float) and not math.isfinite(value) else value


def _number(value: float, sign: str = "+", digits: int = 3) -> str:
    return f"{value:{sign}.{digits}f}" if math.isfinite(value) else "—"


def _turned(row: dict) -> bool:
    """Whether a frame's field was measured to turn or change scale."""
    rotation, scale = row.get("rotation", math.nan), row.get("scale", math.nan)
    return (math.isfinite(rotation) and rotation != 0) or (math.isfinite(scale) and scale != 1)


def _print_table(rows: list[dict]) -> None:
    try:
        folder = os.path.commonpath([os.path.abspath(row["file"]) for row in rows])
        folder = folder if os.path.isdir(folder) else os.path.dirname(folder)
    except ValueError:  # Windows: files on different drives share no folder
        folder = ""
    turned = any(_turned(row) for row in rows)  # else the columns would say nothing
    columns = [
        Column("file", text=True, right=False),
        Column("x"),
        Column("σx", drop=2),
        Column("y"),
        Column("σy", drop=2),
        *((Column("turn (°)", drop=3), Column("scale", drop=4)) if turned else ()),
        Column("ok", right=False),
        Column("reason", text=True, right=False, drop=1),
    ]
    cells = []
    for row in rows:
        rotation, scale = row.get("rotation", math.nan), row.get("scale", math.nan)
        turn = (_number(rotation, "+", 4), _number(scale, "", 5)) if turned else ()
        cells.append(
            (
                os.path.relpath(os.path.abspath(row["file"]), folder) if folder else row["file"],
                _number(row["x"]),
                _number(row["sigma_x"], ""),
                _number(row["y"]),
                _number(row["sigma_y"], ""),
                *turn,
                "yes" if row["ok"] else "no",
                row["reason"],
            )
        )
    title = "Star motion relative to the reference (pixels)"
    print_table(columns, cells, title=title, caption=f"files in {folder}" if folder else "")


def measure(
    reference: Annotated[Path, typer.Argument(help="Reference frame (FITS).")],
    frames: Annotated[
        list[Path], typer.Argument(help="Frames to measure (FITS files, folders or globs).")
    ],
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
    border: Border = 0,
    region: Region = None,
    mask: Mask = None,
    hdu: Hdu = None,
    trim: Trim = True,
    refine: Refine = None,
) -> None:
    """Measure how far the stars moved in each FRAME relative to REFERENCE.

    x is along columns and y along rows; positive means the stars moved to
    higher pixel numbers (the motion of the frame centre). The guide correction
    is the opposite. Where the field turned, turn is the degrees the stars turned
    about the centre (positive from +x toward +y) and scale their separations over
    the reference's. Exit status:
    0 when every frame was measured and trusted, 1 when some were not, 2 when
    the reference or an option cannot be used.
    """
    if refine_problem(refine):
        raise fail(refine_problem(refine))
    try:
        options = geometry(border, region, mask, hdu, trim)
        ref = Reference(reference, **options, **({"refine": refine} if refine else {}))
    except InputError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from error
    paths = discover([str(frame) for frame in frames])
    if not paths:
        raise fail(f"no FITS files in {' '.join(map(str, frames))}")
    rows = [_row(path, ref) for path in paths]
    if as_json:
        clean = [{key: _json_value(value) for key, value in row.items()} for row in rows]
        typer.echo(json.dumps({"reference": str(reference), "frames": clean}, indent=2))
    else:
        _print_table(rows)
    if not all(row["ok"] for row in rows):
        raise typer.Exit(1)
