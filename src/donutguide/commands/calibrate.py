"""``donutguide calibrate``: the measured calibration, with the real mount and camera."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path
from typing import Annotated

import typer

from donutguide.commands.common import fail
from donutguide.commands.observatory import (
    ConfigPath,
    Watch,
    connect_mount,
    folder_source,
    open_config,
    say,
)
from donutguide.guide.calibration import CalibrationError
from donutguide.guide.events import EventBus
from donutguide.guide.journal import Journal
from donutguide.guide.live_calibration import calibrate_from_folder, suggested_pulse_ms
from donutguide.guide.store import Store
from donutguide.mounts.base import MountError

__all__ = ["calibrate"]

_BACKLASH_PULSES = 2


def _log(settings, mount, pulse_ms: float, steps: int) -> tuple[Store | None, EventBus]:
    """The run folder's guide log, a run of its own for this calibration, written from the
    events (each pulse a correction row); no log (said why) when it cannot be written."""
    events = EventBus()
    try:
        store = Store(settings.run.folder / "guide.sqlite", on_problem=say)
    except (OSError, sqlite3.Error) as error:
        say(f"the calibration's pulses are not logged: {error}")
        return None, events
    store.start_run(
        {
            "calibrating": {"pulse_ms": pulse_ms, "steps": steps, "mount": type(mount).__name__},
            "control": {"max_pulse_ms": settings.control.max_pulse_ms},
        }
    )
    events.subscribe(Journal(store, lambda: "calibrating"))
    return store, events


def calibrate(
    config: ConfigPath,
    watch: Watch = None,
    pulse_ms: Annotated[
        float | None,
        typer.Option(help="Length of each pulse, ms (default: walks the stars ~15 px)."),
    ] = None,
    steps: Annotated[int, typer.Option(help="Pulses in each direction.")] = 6,
    frame_timeout: Annotated[
        float, typer.Option(help="Longest wait for a new frame, s (make it > the exposure).")
    ] = 120.0,
    output: Annotated[
        Path | None, typer.Option(help="Where to save it (default RUN_FOLDER/calibration.json).")
    ] = None,
) -> None:
    """Measure the calibration: pulse the mount and watch the stars move in new frames.

    The camera software must keep saving frames into the watched folder while
    this runs. The result is saved as JSON; point camera.calibration at it. Every
    pulse is a correction row (source "calibration") of a run in RUN_FOLDER/guide.sqlite.
    """
    settings = open_config(config)
    if settings.mount.backend == "none":
        raise fail(f'{settings.source}: mount.backend is "none": calibrating needs a mount')
    if (pulse_ms is not None and pulse_ms <= 0) or steps < 2 or frame_timeout <= 0:
        raise fail(
            f"--pulse-ms and --frame-timeout must be > 0 and --steps >= 2, not "
            f"{pulse_ms}, {frame_timeout:g} and {steps}"
        )
    source = folder_source(settings, watch)
    try:
        mount = connect_mount(settings)
    except MountError as error:
        raise fail(f"cannot calibrate: {error}") from None
    store = None
    try:
        rates = settings.mount.guide_rates or mount.guide_rates()
        if pulse_ms is None:
            scale = settings.camera.plate_scale or 1.0
            pulse_ms = suggested_pulse_ms(scale, rates, steps + _BACKLASH_PULSES)
        store, events = _log(settings, mount, pulse_ms, steps)
        say(f"calibrating from new frames in {source.folder}: {steps} x {pulse_ms:.0f} ms pulses")
        calibration = calibrate_from_folder(
            mount,
            source,
            duration_ms=pulse_ms,
            steps=steps,
            backlash_steps=_BACKLASH_PULSES,
            settle=settings.mount.settle,
            frame_timeout=frame_timeout,
            measure_options=settings.measure.reference_kwargs(),
            guide_rates=rates,
            binning_keyword=settings.keywords.binning,
            report=say,
            max_pulse_ms=settings.control.max_pulse_ms,
            publish=events.publish,
        )
    except (CalibrationError, MountError) as error:
        raise fail(f"calibration failed: {error}") from None
    finally:
        mount.close()
        if store is not None:
            store.close()
    path = output or settings.run.folder / "calibration.json"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(calibration.as_dict(), indent=2) + "\n", encoding="utf-8")
    except OSError as error:
        raise fail(f"cannot save the calibration to {path}: {error}") from None
    say(
        f"calibration: camera angle {calibration.camera_angle():.1f} deg, parity "
        f"{calibration.parity():+d}, axes {calibration.angle_between_axes():.1f} deg apart"
    )
    say(f'saved {path}; set camera.calibration = "{path}" in {settings.source}')
