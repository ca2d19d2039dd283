"""``donutguide align``: the shift of every frame of a series, as a table."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import Progress

from donutguide.align.cluster import align_group_on
from donutguide.align.output import write_aligned, write_plot, write_table
from donutguide.align.run import Row, align_group, stacked_reference
from donutguide.align.series import discover, group_frames
from donutguide.commands.common import Border, Hdu, Mask, Region, Trim, geometry
from donutguide.errors import InputError
from donutguide.io import read_frame

__all__ = ["align"]


def _client(address: str, console: Console):
    try:
        from dask.distributed import Client
    except ImportError as error:
        console.print("error: --scheduler needs dask: pip install 'donutguide[dask]'")
        raise typer.Exit(2) from error
    try:
        return Client(address, timeout="10s")
    except OSError as error:
        console.print(f"error: cannot reach the Dask scheduler at {address}: {error}")
        raise typer.Exit(2) from error


def align(
    inputs: Annotated[list[str], typer.Argument(help="FITS files, globs or folders.")],
    output: Annotated[
        Path, typer.Option("--output", "-o", help="Table to write: .ecsv, .csv or .json.")
    ] = Path("shifts.ecsv"),
    reference: Annotated[
        Path | None, typer.Option(help="Reference frame (default: the first in time order).")
    ] = None,
    reference_stack: Annotated[
        int, typer.Option(help="Median of the first N frames, aligned, as the reference.")
    ] = 1,
    jobs: Annotated[int | None, typer.Option(help="Processes (default: all cores).")] = None,
    plot: Annotated[Path | None, typer.Option(help="PNG of x and y against time.")] = None,
    write_aligned_to: Annotated[
        Path | None, typer.Option("--write-aligned", help="Folder for the aligned frames.")
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(help="A Dask scheduler (tcp://HOST:PORT) to spread the work over."),
    ] = None,
    border: Border = 0,
    region: Region = None,
    mask: Mask = None,
    hdu: Hdu = None,
    trim: Trim = True,
) -> None:
    """Measure every frame of a series against a reference and write a table.

    Frames of different fields, filters, binnings or sizes are grouped, each group
    with its own reference. Frames that cannot be read or measured are rows with
    ok=False and the reason. Exit status 1 when any frame failed.
    """
    console = Console(stderr=True)
    paths = discover(inputs)
    if not paths:
        console.print(f"error: no FITS files in {' '.join(inputs)}")
        raise typer.Exit(2)
    options = geometry(border, region, mask, hdu, trim)
    options.pop("hdu")
    groups, unreadable = group_frames(paths)
    rows = [Row(str(m.path), "", m.time, m.exposure, m.filter, reason=m.error) for m in unreadable]
    client = _client(scheduler, console) if scheduler else None
    with Progress(console=console, transient=True) as progress:
        task = progress.add_task("measuring", total=sum(len(g.members) for g in groups))
        for group in groups:
            try:
                if reference is not None and len(groups) == 1:
                    image = read_frame(reference).data
                elif reference_stack > 1:
                    image = stacked_reference(group.members, reference_stack, options)
                else:
                    image = read_frame(group.members[0].path).data
                if client is not None:
                    rows += align_group_on(
                        client, group, image, options, progress=lambda: progress.advance(task)
                    )
                else:
                    rows += align_group(
                        group, image, options, jobs=jobs, progress=lambda: progress.advance(task)
                    )
            except InputError as error:
                console.print(f"error: group {group.label}: {error}")
                raise typer.Exit(2) from error
            console.print(
                f"group {group.label}: {len(group.members)} frames, reference "
                f"{reference or group.members[0].path}"
            )
    if client is not None:
        client.close()
    write_table(rows, output)
    if plot is not None:
        write_plot(rows, plot)
    if write_aligned_to is not None:
        count = write_aligned(rows, write_aligned_to)
        console.print(f"wrote {count} aligned frames to {write_aligned_to}")
    failed = sum(not r.ok for r in rows)
    console.print(f"{len(rows)} frames, {failed} not measured or not trusted; table: {output}")
    if failed:
        raise typer.Exit(1)
