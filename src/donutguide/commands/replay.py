"""``donutguide replay``: a real night's PHD2 guide log guided again by every controller."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated

import typer

from donutguide.commands.common import fail
from donutguide.errors import InputError
from donutguide.guide.replay import read_guide_log
from donutguide.guide.replay.night import PERIODS, replay_log

__all__ = ["replay"]

_NAMES = {
    "donutguide": "donutguide default",
    "pid": "donutguide plain PID",
    "phd2_default": "PHD2 defaults",
    "logged": "the log itself",
    "unguided": "no guiding",
}


def _table(title: str, replayed) -> list[str]:
    """One table: a row per controller, RMS (px, arcsec) all / first 10 min / rest."""
    lines = [
        title,
        f"  {'controller':<22}{'RA px':>7}{'Dec px':>8}{'total':>7}{'arcsec':>8}"
        f"{'first 10':>10}{'rest':>7}{'pulses':>8}{'pulse s':>9}",
    ]
    for name in replayed.names:
        a, early, rest = (replayed.summary(name, period) for period in PERIODS)
        lines.append(
            f"  {_NAMES[name]:<22}{a.rms_ra_px:7.3f}{a.rms_dec_px:8.3f}{a.rms_px:7.3f}"
            f"{a.rms_arcsec:8.2f}{early.rms_px:10.3f}{rest.rms_px:7.3f}{a.pulses:8d}"
            f"{a.pulse_seconds:9.1f}"
        )
    return lines


def replay(
    log: Annotated[Path, typer.Argument(help="A PHD2 guide log (PHD2's or donutguide's).")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the results as JSON.")] = False,
    backlash_dec: Annotated[
        float,
        typer.Option(
            "--backlash-dec",
            metavar="MS",
            help="Dec backlash to replay with, ms of guide pulse (0: none).",
        ),
    ] = 0.0,
) -> None:
    """Guide a real night again: each section of a PHD2 guide log rebuilt and replayed.

    Each section's open-loop error is rebuilt from the raw distances and the pulses
    sent (dithers and lock moves undone), then guided again frame by frame at the
    log's own times by donutguide's default controller, its plain PID and PHD2's
    defaults (Hysteresis / Resist Switch), beside the log's own result and no guiding.
    RMS is PHD2's: the standard deviation of the distances, settling left out.

    Example: donutguide replay PHD2_GuideLog_2017-02-07_190949.txt --backlash-dec 500
    """
    if not (math.isfinite(backlash_dec) and backlash_dec >= 0):
        raise fail(f"--backlash-dec {backlash_dec}: expected a number of ms >= 0")
    if not log.is_file():
        raise fail(f"{log}: no such file; expected a PHD2 guide log")
    try:
        replayed = replay_log(read_guide_log(log), backlash_dec)
    except InputError as error:
        raise fail(str(error)) from None
    if not replayed.sections:
        raise fail(f"{log}: no guiding section with at least two frames")
    if as_json:
        typer.echo(json.dumps(replayed.as_dict(), indent=1))
        return
    for number, section in enumerate(replayed.sections, 1):
        s = section.open_loop.section
        title = (
            f"section {number}: {s.started}, {s.frames} frames, {s.exposure:g} s exposures, "
            f"{s.time[-1] / 3600:.2f} h"
        )
        typer.echo("\n".join(_table(title, section)))
    hours = sum(s.open_loop.section.time[-1] for s in replayed.sections) / 3600
    typer.echo(
        "\n".join(_table(f"night: {len(replayed.sections)} sections, {hours:.2f} h", replayed))
    )
