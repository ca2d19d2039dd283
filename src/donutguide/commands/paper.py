"""``donutguide paper`` and ``donutguide limit-mag``: the paper's tests, rerun."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from donutguide.commands.checks import existing_folder, writable_folder
from donutguide.commands.common import fail
from donutguide.paper.limits import limiting_magnitude, with_options

__all__ = ["limit_mag", "paper"]


def paper(
    out: Annotated[Path, typer.Option(help="Folder for report.md and the figures.")] = Path(
        "runs/paper"
    ),
    quick: Annotated[bool, typer.Option(help="Reduced trial counts (about a minute).")] = False,
    data: Annotated[
        Path, typer.Option(help="Folder of the real frames (see its MANIFEST.md).")
    ] = Path("../shared/data/real"),
) -> None:
    """Rerun every test of McCormac et al. (2013) and write OUT/report.md with figures."""
    from donutguide.paper.run import run_all

    problems = [existing_folder(data, "--data"), writable_folder(out, "--out")]
    if any(problems):
        raise fail("\n".join(filter(None, problems)))
    sections = run_all(out, quick, data, progress=lambda name: typer.echo(f"running {name}"))
    typer.echo(f"report: {out / 'report.md'}")
    for section in sections:  # every check, whole: one line each, however long
        agree = sum(section.checks.values())
        typer.echo(f"{section.title}: {agree} of {len(section.checks)} checks as the paper")
        for name, ok in section.checks.items():
            typer.echo(f"  {'agrees' if ok else 'DIFFERS'}: {name}")


def limit_mag(
    exposure: Annotated[list[float], typer.Argument(help="Exposure times (s).")],
    aperture: Annotated[float, typer.Option(help="Telescope aperture (m).")] = 1.0,
    plate_scale: Annotated[float, typer.Option(help="Arcsec per pixel.")] = 0.5,
    read_noise: Annotated[float, typer.Option(help="Read noise (e-).")] = 10.0,
    dark: Annotated[float, typer.Option(help="Dark current (e-/s/px).")] = 0.2,
    fwhm: Annotated[float, typer.Option(help="Star FWHM (px).")] = 2.5,
    radius: Annotated[
        float | None, typer.Option(help="Photometric aperture radius (px) [default: the FWHM].")
    ] = None,
    background_pixels: Annotated[
        float | None,
        typer.Option(
            help="Pixels the sky level is estimated from (n_B of the CCD equation) "
            "[default: as many as the aperture]; 'inf' for a sky known exactly."
        ),
    ] = None,
    efficiency: Annotated[float, typer.Option(help="Total efficiency (0-1).")] = 0.5,
    sky: Annotated[float, typer.Option(help="Sky brightness (V mag/arcsec^2).")] = 18.0,
    snr: Annotated[float, typer.Option(help="SNR the guide star must reach.")] = 15.0,
) -> None:
    """The faintest V magnitude of a guide star reaching the signal-to-noise ratio
    --snr (15 unless given) at each EXPOSURE time (seconds).

    Uses Howell's CCD equation with the paper's Table 3 as defaults (a 1 m telescope).
    """
    radius = fwhm if radius is None else radius
    problems = [
        f"--{name} must be a positive number, got {value}"
        for name, value in (
            ("aperture", aperture),
            ("plate-scale", plate_scale),
            ("fwhm", fwhm),
            ("radius", radius),
            ("snr", snr),
            ("background-pixels", math.inf if background_pixels is None else background_pixels),
        )
        if not (value > 0 and (math.isfinite(value) or name == "background-pixels"))
    ]
    problems += [
        f"--{name} must be zero or more, got {value}"
        for name, value in (("read-noise", read_noise), ("dark", dark))
        if not (value >= 0 and math.isfinite(value))
    ]
    if not 0 < efficiency <= 1:
        problems.append(f"--efficiency must be in (0, 1], got {efficiency}")
    if not math.isfinite(sky):
        problems.append(f"--sky must be a magnitude per square arcsecond, got {sky}")
    problems += [
        f"exposure times must be positive seconds, got {seconds}"
        for seconds in exposure
        if not (seconds > 0 and math.isfinite(seconds))
    ]
    if problems:
        raise fail("\n".join(problems))
    telescope = with_options(
        aperture=aperture,
        plate_scale=plate_scale,
        read_noise=read_noise,
        dark=dark,
        fwhm=fwhm,
        radius=radius,
        efficiency=efficiency,
        sky=sky,
        target_snr=snr,
        background_pixels=background_pixels,
    )
    typer.echo(f"exposure    faintest guide star (V mag) reaching SNR {snr:g} (--snr)")
    for seconds in exposure:
        try:
            magnitude = limiting_magnitude(telescope, seconds)
        except (OverflowError, ValueError, ZeroDivisionError):
            magnitude = math.nan
        if not math.isfinite(magnitude):
            raise fail(
                f"no limiting magnitude at {seconds:g} s: the options give no finite answer "
                "(values too large or too small for the CCD equation)"
            )
        typer.echo(f"{seconds:8.1f} s  V = {magnitude:6.2f} mag")
