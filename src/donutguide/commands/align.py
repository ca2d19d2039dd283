"""``donutguide align``: the shift of every frame of a series, as a table."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from donutguide.align.cluster import align_group_on
from donutguide.align.output import write_aligned, write_table
from donutguide.align.plot import write_plot
from donutguide.align.run import Row, align_group, stacked_reference
from donutguide.align.series import discover, group_frames
from donutguide.commands.checks import (
    existing_inputs,
    scheduler_address,
    whole_number,
    writable_file,
    writable_folder,
)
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
from donutguide.errors import InputError
from donutguide.io import read_frame

__all__ = ["align"]

_COLUMNS = (
    TextColumn("{task.description}"),
    BarColumn(),
    MofNCompleteColumn(),
    TimeRemainingColumn(),
)
_EVERY = 25  # frames between progress lines when the console is not a terminal


_TABLES = (".ecsv", ".csv", ".json")


def _client(address: str):
    try:
        from dask.distributed import Client
    except ImportError as error:
        raise fail("--scheduler needs dask: pip install 'donutguide[dask]'") from error
    try:
        return Client(address, timeout="10s")
    except (OSError, ValueError, TypeError) as error:
        raise fail(f"cannot reach the Dask scheduler at {address} ({error})") from error


def _problems(inputs, output, plot, write_aligned_to, jobs, scheduler, refine) -> list[str]:
    """What is wrong with the options, found before any frame is read."""
    problems = [
        refine_problem(refine),
        existing_inputs(inputs),
        writable_file(output, "--output", _TABLES),
        plot and writable_file(plot, "--plot", (".png",)),
        whole_number(jobs, "--jobs", 1),
        scheduler_address(scheduler),
    ]
    found = [problem for problem in problems if problem]
    if not found and write_aligned_to is not None:
        found += filter(None, [writable_folder(write_aligned_to, "--write-aligned")])
    return found


def _checked_hdu(hdu: int | str | None, first: Path) -> None:
    """Exit 2 unless the first frame has the HDU asked for."""
    if hdu is None:
        return
    try:
        read_frame(first, hdu)
    except InputError as error:
        raise fail(f"--hdu {hdu}: {error}") from error


def _reference_image(group, reference, single: bool, stack: int, options: dict):
    hdu = options.get("hdu")
    if reference is not None and single:
        return read_frame(reference, hdu).data
    if stack > 1:
        return stacked_reference(group.members, stack, options)
    return read_frame(group.members[0].path, hdu).data


def _measure_groups(groups, reference, reference_stack, options, jobs, client, console, done):
    """Measure every group, appending each row to ``done`` as it comes."""
    total = sum(len(g.members) for g in groups)
    quiet = not console.is_terminal  # a log file gets a line every few frames instead
    with Progress(*_COLUMNS, console=console, transient=True, disable=quiet) as progress:
        task = progress.add_task("measuring", total=total)

        def each(row: Row) -> None:
            done.append(row)
            progress.advance(task)
            if quiet and len(done) % _EVERY == 0:
                console.print(f"measured {len(done)} of {total} frames")

        for group in groups:
            try:
                image = _reference_image(
                    group, reference, len(groups) == 1, reference_stack, options
                )
                if client is not None:
                    align_group_on(client, group, image, options, progress=each)
                else:
                    align_group(group, image, options, jobs=jobs, progress=each)
            except InputError as error:
                raise fail(f"group {group.label}: {error}") from error
            console.print(
                f"group {group.label}: {len(group.members)} frames, reference "
                f"{reference or group.members[0].path}"
            )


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
    refine: Refine = None,
) -> None:
    """Measure every frame of a series against a reference and write a table.

    Frames of different fields, filters, binnings or sizes are grouped, each group
    with its own reference. Frames that cannot be read or measured are rows with
    ok=False and the reason. Exit status 1 when any frame failed, 2 when an option
    cannot be used (said before any frame is measured), 130 when stopped by Ctrl-C
    (the frames measured so far are written).
    """
    console = Console(stderr=True, markup=False, highlight=False, soft_wrap=True)
    problems = _problems(inputs, output, plot, write_aligned_to, jobs, scheduler, refine)
    if reference is not None and not reference.is_file():
        problems.append(f"--reference {reference}: no such file; expected a FITS frame")
    if problems:
        raise fail("\n".join(problems))
    paths = discover(inputs)
    if not paths:
        raise fail(f"no FITS files in {' '.join(inputs)}")
    stack_problem = whole_number(reference_stack, "--reference-stack", 1, len(paths))
    if stack_problem:
        raise fail(f"{stack_problem} (the frames found)")
    options = geometry(border, region, mask, hdu, trim)
    if refine is not None:
        options["refine"] = refine
    _checked_hdu(options["hdu"], paths[0])
    groups, unreadable = group_frames(paths)
    rows = [Row(str(m.path), "", m.time, m.exposure, m.filter, reason=m.error) for m in unreadable]
    client = _client(scheduler) if scheduler else None
    done: list[Row] = []
    try:
        _measure_groups(groups, reference, reference_stack, options, jobs, client, console, done)
    except KeyboardInterrupt:
        write_table(rows + done, output)
        total = sum(len(g.members) for g in groups)
        console.print(
            f"stopped: {len(done)} of {total} frames measured; the table of those is in {output}"
        )
        raise typer.Exit(130) from None
    finally:
        if client is not None:
            client.close()
    rows += _in_time_order(done, groups)
    _write_outputs(rows, output, plot, console, aligned_to=write_aligned_to, hdu=options["hdu"])
    failed = sum(not r.ok for r in rows)
    console.print(f"{len(rows)} frames, {failed} not measured or not trusted; table: {output}")
    if failed:
        raise typer.Exit(1)


def _in_time_order(done: list[Row], groups) -> list[Row]:
    """The rows group by group, each in time order (a cluster returns them as they finish)."""
    by_file = {row.file: row for row in done}
    return [by_file[str(m.path)] for g in groups for m in g.members if str(m.path) in by_file]


def _write_outputs(rows, output, plot, console, *, aligned_to, hdu) -> None:
    """The table, the plot and the frames aligned into the folder ``aligned_to`` (None:
    not written), read from ``hdu``."""
    quiet = not console.is_terminal
    with Progress(*_COLUMNS[:2], console=console, transient=True, disable=quiet) as progress:
        progress.add_task(f"writing {output}", total=None)
        write_table(rows, output)
        if plot is not None:
            write_plot(rows, plot)
        if aligned_to is not None:
            trusted = sum(row.ok for row in rows)
            console.print(f"writing {trusted} aligned frames to {aligned_to}")
            count = write_aligned(rows, aligned_to, hdu)
            console.print(f"wrote {count} aligned frames to {aligned_to}")
