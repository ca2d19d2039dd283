"""``donutguide guide`` and ``donutguide calibrate``: a real night, from the watched folder."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Annotated

import typer

from donutguide.commands.observatory import (
    fail,
    folder_source,
    open_config,
    open_mount,
    stop_on_signals,
)
from donutguide.config import Config, ConfigError
from donutguide.guide.calibration import Calibration, CalibrationError
from donutguide.guide.live_calibration import calibrate_from_folder
from donutguide.guide.loop import Guider, Step
from donutguide.guide.references import ReferenceLibrary
from donutguide.guide.store import Store
from donutguide.guide.watch import guide_folder
from donutguide.mounts.base import MountError
from donutguide.sources.folder import Arrival

__all__ = ["calibrate", "guide"]

ConfigPath = Annotated[
    Path, typer.Option("--config", "-c", help="The observatory.toml (see `config init`).")
]
Watch = Annotated[
    Path | None,
    typer.Option(help="Folder the camera software saves frames into (default: run.watch)."),
]


def _say(message: str) -> None:
    typer.echo(f"{time.strftime('%H:%M:%S')}  {message}")


def _line(arrival: Arrival, step: Step | None) -> str:
    if step is None:
        return f"{arrival.path.name}: {arrival.status}: {arrival.reason}"
    shift = step.shift
    if shift is None:
        return f"{arrival.path.name}: {step.message}"
    said = [
        f"{p.direction.value} {p.applied_ms:.0f} ms" if p.applied_ms > 0 else p.note
        for p in step.pulses
        if p is not None
    ]
    sent = ", ".join(dict.fromkeys(said))  # a reason shared by both axes, once
    text = f"{arrival.path.name}: x {shift.x:+7.3f}  y {shift.y:+7.3f} px  [{step.state.value}]"
    if not shift.ok or step.message:
        return f"{text}  {step.message}"
    return f"{text}  {sent or 'no pulse needed'}"


def _calibration(config: Config, mount) -> Calibration:
    try:
        rates = config.mount.guide_rates or mount.guide_rates()
        return config.guide_calibration(
            guide_rates=rates, declination=mount.declination(), pier_side=mount.pier_side()
        )
    except (MountError, ConfigError) as error:
        raise fail(
            f"cannot make the calibration: {error} (set mount.guide_rates, or camera.calibration, "
            "or start with the mount reachable)"
        ) from None


def guide(config: ConfigPath, watch: Watch = None) -> None:
    """Guide the mount from the science frames saved into the watched folder.

    Every frame is measured against the field's reference (the first frame,
    or the one kept from an earlier night); trusted shifts become pulses sent
    through the configured mount. Everything goes into RUN_FOLDER/guide.sqlite.
    Stop with Ctrl-C.
    """
    settings = open_config(config)
    folder = settings.run.folder
    store = Store(folder / "guide.sqlite")
    pending: list[str] = []
    mount = open_mount(settings, pending.append)
    guider = Guider(
        mount,
        _calibration(settings, mount),
        store,
        ReferenceLibrary(folder / "references"),
        settings.control,
        max_shift=settings.measure.max_shift,
        cadence=settings.run.cadence or 60.0,
        measure_options={
            k: v for k, v in settings.measure.reference_kwargs().items() if k != "max_shift"
        },
    )

    def event(message: str) -> None:
        guider.note(time.time(), message)
        _say(message)

    for message in pending:
        event(message)
    mount.on_event = event
    source = folder_source(settings, watch, done=store.has_file)
    _say(f"watching {source.folder} — log {store.path}; Ctrl-C to stop")
    try:
        guide_folder(
            guider,
            source,
            keywords=settings.keywords,
            settle=settings.mount.settle,
            stop=stop_on_signals(),
            report=lambda arrival, step: _say(_line(arrival, step)),
        )
    finally:
        summary = store.summary()
        mount.close()
        store.close()
    rms = summary["rms_px"]
    _say(
        f"stopped: {summary['frames']} frames, {summary['rejected']} not trusted"
        + (f", rms {rms:.3f} px" if math.isfinite(rms) else "")
        + f"; log {folder / 'guide.sqlite'}"
    )


def calibrate(
    config: ConfigPath,
    watch: Watch = None,
    pulse_ms: Annotated[float, typer.Option(help="Length of each calibration pulse, ms.")] = 1000,
    steps: Annotated[int, typer.Option(help="Pulses in each direction.")] = 6,
    output: Annotated[
        Path | None, typer.Option(help="Where to save it (default RUN_FOLDER/calibration.json).")
    ] = None,
) -> None:
    """Measure the calibration: pulse the mount and watch the stars move in new frames.

    The camera software must keep saving frames into the watched folder while
    this runs. The result is saved as JSON; point camera.calibration at it.
    """
    settings = open_config(config)
    if settings.mount.backend == "none":
        raise fail(f'{settings.source}: mount.backend is "none": calibrating needs a mount')
    if pulse_ms <= 0 or steps < 2:
        raise fail(f"--pulse-ms must be > 0 and --steps >= 2, not {pulse_ms:g} and {steps}")
    mount = open_mount(settings, _say)
    if not mount.available:
        raise fail(f"the mount is not reachable: {mount.problem}")
    source = folder_source(settings, watch)
    _say(f"calibrating from new frames in {source.folder}")
    try:
        calibration = calibrate_from_folder(
            mount,
            source,
            duration_ms=pulse_ms,
            steps=steps,
            settle=settings.mount.settle,
            measure_options=settings.measure.reference_kwargs(),
            binning_keyword=settings.keywords.binning,
            report=_say,
        )
    except (CalibrationError, MountError) as error:
        raise fail(f"calibration failed: {error}") from None
    finally:
        mount.close()
    path = output or settings.run.folder / "calibration.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(calibration.as_dict(), indent=2) + "\n", encoding="utf-8")
    _say(
        f"calibration: camera angle {calibration.camera_angle():.1f} deg, parity "
        f"{calibration.parity():+d}, axes {calibration.angle_between_axes():.1f} deg apart"
    )
    _say(f'saved {path}; set camera.calibration = "{path}" in {settings.source}')
