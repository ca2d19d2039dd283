"""``donutguide assist``: the guiding assistant, on a simulated night or a PHD2 guide log.

With guide output off the star shows what the mount and the sky do; the assistant
measures it (`donutguide.guide.assist`) and recommends the min-move and how to meet
the Dec backlash; ``--apply`` writes them into the configuration file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from donutguide.commands.common import fail
from donutguide.config import ConfigError
from donutguide.config.edit import set_keys_in_file
from donutguide.errors import InputError
from donutguide.guide.assist import Assessment, assess
from donutguide.guide.replay import read_guide_log
from donutguide.guide.replay.rebuild import rebuild
from donutguide.night import NIGHTS

__all__ = ["assist"]


def _from_log(path: Path, section: int | None) -> tuple[Assessment, tuple[float, float]]:
    """The assessment of a log's longest section (or the one asked for), and its rates."""
    sections = read_guide_log(path).sections
    if section is not None and not 0 <= section < len(sections):
        msg = f"{path} has sections 0 to {len(sections) - 1}; --section {section} is not one"
        raise InputError(msg)
    chosen = sections[section] if section is not None else max(sections, key=lambda s: s.frames)
    if not chosen.plate_scale > 0:
        msg = f"{path}: the section has no 'Pixel scale = ...' line; the assistant needs it"
        raise InputError(msg)
    loop = rebuild(chosen)
    keep = ~chosen.settling
    assessment = assess(
        chosen.time[keep],
        loop.ra[keep],
        loop.dec[keep],
        plate_scale=chosen.plate_scale,
        declination=chosen.declination,
        exposure=chosen.exposure or float(chosen.time[1] - chosen.time[0]),
    )
    return assessment, (chosen.x_rate / 1000.0, chosen.y_rate / 1000.0)


def _settings(assessment: Assessment, rates: tuple[float, float]) -> dict[str, dict]:
    """The configuration keys the recommendations set."""
    deadband = min(assessment.min_move_ra / rates[0], assessment.min_move_dec / rates[1])
    control: dict = {"deadband_ms": round(deadband, 1)}
    if assessment.backlash_ms is not None and assessment.backlash_ms > 3000.0:
        control["dec_guiding"] = "south" if assessment.drift_dec >= 0 else "north"
    return {"control": control}


def _lines(a: Assessment) -> list[str]:
    scale = a.plate_scale
    lines = [
        f"{a.frames} frames over {a.span_s / 60:.1f} min, {a.exposure:g} s exposures, "
        f"{scale:g} arcsec/px",
        f'high-pass RMS: RA {a.rms_ra:.2f} px ({a.rms_ra * scale:.2f}"), '
        f'Dec {a.rms_dec:.2f} px ({a.rms_dec * scale:.2f}")',
        f"drift: RA {a.drift_ra:+.3f} px/min, Dec {a.drift_dec:+.3f} px/min",
        f"polar alignment error: {a.polar_error_arcmin:.1f} arcmin",
        f"RA peak to peak (drift removed): {a.ra_peak_to_peak:.2f} px",
    ]
    if a.periodic is None:
        lines.append("periodic error: none found (needs two periods held and a clear peak)")
    else:
        p = a.periodic
        lines.append(
            f'periodic error: {p.amplitude:.2f} px ({p.amplitude * scale:.1f}") amplitude, '
            f"period {p.period:.0f} s"
        )
    if a.backlash_ms is not None:
        lines.append(f"Dec backlash: {a.backlash_ms:.0f} ms")
    return lines + [f"recommended: {advice}" for advice in a.advice]


def assist(
    log: Annotated[
        Path | None, typer.Argument(help="A PHD2 guide log to assess (instead of --simulate).")
    ] = None,
    simulate: Annotated[
        bool, typer.Option("--simulate", help="Assess a simulated night (no hardware).")
    ] = False,
    night: Annotated[
        str, typer.Option(help=f"The simulated night: {', '.join(NIGHTS)}.")
    ] = "small",
    minutes: Annotated[
        float, typer.Option(help="Minutes with guide output off (--simulate).")
    ] = 20.0,
    section: Annotated[
        int | None, typer.Option(help="Which section of the log (default: the longest).")
    ] = None,
    config: Annotated[Path, typer.Option(help="The configuration file --apply writes to.")] = Path(
        "observatory.toml"
    ),
    apply: Annotated[
        bool, typer.Option("--apply", help="Write the recommended settings into --config.")
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the results as JSON.")] = False,
) -> None:
    """Measure seeing, drift, polar alignment, periodic error and Dec backlash; recommend
    min-move and backlash settings.
    """
    if (log is None) == (not simulate):
        raise fail("give a PHD2 guide log or --simulate (one of them)")
    if simulate and night not in NIGHTS:
        raise fail(f"no night {night!r}; choose one of {', '.join(NIGHTS)}")
    if simulate and not 2.0 <= minutes <= 600.0:
        raise fail(f"--minutes must be between 2 and 600, got {minutes:g}")
    truth: dict = {}
    try:
        if simulate:
            from donutguide.night_assist import assist_simulated

            run = assist_simulated(NIGHTS[night], minutes)
            assessment, rates, truth = run.assessment, run.rates, run.truth
        else:
            assessment, rates = _from_log(log, section)
    except InputError as error:
        raise fail(str(error)) from None
    settings = _settings(assessment, rates)
    if apply:
        try:
            set_keys_in_file(config, settings)
        except ConfigError as error:
            raise fail(str(error)) from None
    if as_json:
        out = {"assessment": assessment.as_dict(), "settings": settings, "applied": apply}
        if truth:
            out["truth"] = truth
        typer.echo(json.dumps(out, indent=2))
        return
    lines = _lines(assessment)
    keys = ", ".join(f"{t}.{k} = {v!r}" for t, kv in settings.items() for k, v in kv.items())
    lines.append(
        f"{'wrote' if apply else 'to set (--apply)'}: {keys}" + (f" in {config}" if apply else "")
    )
    typer.echo("\n".join(lines))
