"""``donutguide demo``: a whole simulated night, unguided and guided, no hardware."""

from __future__ import annotations

import json
import signal
from dataclasses import replace
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import Progress

from donutguide.commands.checks import writable_folder
from donutguide.commands.common import fail
from donutguide.commands.tables import Column, print_table
from donutguide.guide.store import Store
from donutguide.night import NIGHTS, simulate_night, with_plain_pid

__all__ = ["demo"]


def _plot(result, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(11, 5), constrained_layout=True)
    for run, marker, colour in (("unguided", ".", "tab:red"), ("guided", "+", "tab:blue")):
        xy = result.positions.get(run)
        if xy is None:
            continue
        axes[0].plot(xy[:, 0], xy[:, 1], marker, color=colour, ms=4, label=run)
        hours = result.times[run] / 3600.0
        axes[1].plot(hours, xy[:, 0], marker, color=colour, ms=3, label=f"{run} x")
        axes[1].plot(hours, xy[:, 1], marker, color=colour, ms=3, alpha=0.4, label=f"{run} y")
    axes[0].set(
        xlabel="x (px)",
        ylabel="y (px)",
        aspect="equal",
        title="Star position relative to the first frame",
    )
    axes[1].set(xlabel="time (h)", ylabel="position (px)", title="Position through the night")
    for axis in axes:
        axis.legend(loc="best", fontsize=8)
        axis.grid(alpha=0.3)
    inset = axes[0].inset_axes([0.62, 0.06, 0.34, 0.34])
    guided = result.positions.get("guided")
    if guided is not None:
        inset.plot(guided[:, 0], guided[:, 1], "+", color="tab:blue", ms=3)
        inset.set_title("guided", fontsize=8)
        inset.tick_params(labelsize=7)
    figure.savefig(path, dpi=110)
    plt.close(figure)


def _table(summary: dict, baseline: dict | None) -> None:
    columns = [Column("run", text=True, right=False)]
    for name in ("rms x", "rms y", "rms", "p-p x", "p-p y", "frames", "rejected"):
        columns.append(Column(name, drop=2 if name.startswith("p-p") else 0))
    rows = [("unguided", summary), ("guided", summary)]
    if baseline is not None:
        rows.append(("guided, plain PID", baseline))
    cells = []
    for label, values in rows:
        run = "unguided" if label == "unguided" else "guided"
        if f"{run}_rms_px" not in values:
            continue
        numbers = ("rms_x_px", "rms_y_px", "rms_px", "ptp_x_px", "ptp_y_px")
        cells.append(
            (
                label,
                *(f"{values[f'{run}_{k}']:.3f}" for k in numbers),
                str(values[f"{run}_frames"]),
                str(values[f"{run}_rejected"]),
            )
        )
    print_table(columns, cells, title=f"Simulated night '{summary['night']}' (pixels)")


def _stop(signum, frame):  # SIGTERM stops like Ctrl-C: cleanly, saying where the log is
    raise KeyboardInterrupt


def demo(
    night: Annotated[str, typer.Option(help=f"Which night: {', '.join(NIGHTS)}.")] = "default",
    out: Annotated[Path, typer.Option(help="Run folder for the log and the plot.")] = Path(
        "runs/demo"
    ),
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
    compare_pid: Annotated[
        bool, typer.Option(help="Also guide the night with a plain PID (the original settings).")
    ] = False,
    hours: Annotated[
        float | None, typer.Option(help="Length of the night (default: the night's own).")
    ] = None,
) -> None:
    """Simulate a night of guiding: the same mount unguided, then guided.

    Writes the SQLite guide log and a plot like the paper's Fig. 10 into OUT,
    and prints RMS and peak-to-peak of the star positions (pixels).
    """
    if night not in NIGHTS:
        typer.echo(f"error: no night {night!r}; choose one of {', '.join(NIGHTS)}", err=True)
        raise typer.Exit(2)
    chosen = NIGHTS[night] if hours is None else replace(NIGHTS[night], hours=hours)
    if chosen.hours <= 0:
        typer.echo(f"error: --hours must be positive, got {hours}", err=True)
        raise typer.Exit(2)
    folder = out / night
    problem = writable_folder(folder, "--out")
    if problem:
        raise fail(problem)
    frames = int(chosen.hours * 3600 / (chosen.exposure + chosen.readout))
    total = frames * (3 if compare_pid else 2)
    console = Console(stderr=True, markup=False)
    baseline = None
    signal.signal(signal.SIGTERM, _stop)
    try:
        with Progress(console=console, transient=True, disable=as_json) as progress:
            task = progress.add_task(f"night '{night}'", total=total)
            result = simulate_night(chosen, folder, progress=lambda: progress.advance(task))
            if compare_pid:
                pid = simulate_night(
                    chosen,
                    folder / "plain-pid",
                    control=with_plain_pid(),
                    progress=lambda: progress.advance(task),
                    runs=("guided",),
                )
                baseline = pid.summary()
    except KeyboardInterrupt:
        log = folder / "guide.sqlite"
        so_far = Store(log).summary() if log.exists() else {}
        typer.echo(f"stopped; guided so far: {so_far}; the log is in {log}", err=True)
        raise typer.Exit(130) from None
    summary = result.summary()
    if baseline is not None:
        summary["plain_pid_rms_px"] = baseline["guided_rms_px"]
    plot = folder / "positions.png"
    _plot(result, plot)
    summary.update({"log": str(folder / "guide.sqlite"), "plot": str(plot)})
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
        return
    _table(summary, baseline)
    typer.echo(  # one line, never wrapped inside a path
        f"guided RMS is {summary['unguided_rms_px'] / summary['guided_rms_px']:.0f}x "
        f"lower than unguided; log: {summary['log']}; plot: {summary['plot']}"
    )
