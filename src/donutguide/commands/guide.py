"""``donutguide guide``: a real night, from the frames saved into the watched folder."""

from __future__ import annotations

import dataclasses
import math
import sqlite3
import time
from pathlib import Path
from typing import Annotated

import typer

from donutguide.commands.camera import CameraOption, camera_source
from donutguide.commands.common import fail
from donutguide.commands.files import guide_calibration
from donutguide.commands.monitor import MonitorPort, serving_monitor
from donutguide.commands.observatory import (
    Watch,
    folder_source,
    open_config,
    open_mount,
    say,
    stop_on_signals,
)
from donutguide.commands.phd2 import serve_phd2
from donutguide.commands.simulate import simulation
from donutguide.config import Config, ConfigError
from donutguide.errors import InputError
from donutguide.guide.calibration import Calibration
from donutguide.guide.events import Alert, Event, MountBack, MountLost
from donutguide.guide.lock import RunFolderLocked, RunLock
from donutguide.guide.loop import Guider, Step
from donutguide.guide.phd2_live import LivePHD2Log
from donutguide.guide.references import ReferenceLibrary
from donutguide.guide.store import Store
from donutguide.guide.watch import guide_folder
from donutguide.mounts.base import MountError
from donutguide.settings import GuideSettings
from donutguide.sources.folder import Arrival

__all__ = ["guide"]


def _pulses(step: Step) -> str:
    """The pulses of a step in words; a reason shared by the pulses not sent, said once."""
    sent, unsent, notes = [], [], []
    for pulse in step.pulses:
        if pulse is None:
            continue
        what = f"{pulse.direction.value} {pulse.requested_ms:.0f} ms"
        if pulse.applied_ms > 0:
            sent.append(what)
        else:
            unsent.append(what)
            notes.append(pulse.note)
    if len(set(notes)) == 1:
        sent.append(f"{', '.join(unsent)} ({notes[0]})")
    else:
        sent += [f"{what} ({note})" for what, note in zip(unsent, notes, strict=True)]
    return ", ".join(sent) or "no pulse needed"


def _line(arrival: Arrival, step: Step | None) -> str:
    name = arrival.path.name
    if step is None:
        return f"{name}: {arrival.status}: {arrival.reason.replace(str(arrival.path), name)}"
    shift = step.shift
    if shift is None:
        return f"{name}: {step.message}"
    text = f"{name}: x {shift.x:+7.3f}  y {shift.y:+7.3f} px  [{step.state.value}]"
    return f"{text}  {step.message if not shift.ok or step.message else _pulses(step)}"


def _console(event: Event) -> None:
    """Say what the mount and its driver tell, and the guider's warnings (how the RA
    pulses are sized when the mount gives no declination, a corrupt stored reference);
    the frames are said by ``report``."""
    if isinstance(event, (MountLost, MountBack)) or (
        isinstance(event, Alert) and (event.source == "mount" or event.level != "info")
    ):
        say(event.message)


def _calibration(config: Config, mount) -> Calibration:
    """The calibration as made; the guide rates from the file, the config or the mount."""
    rates = config.mount.guide_rates
    if rates is None and config.camera.calibration is None:
        try:
            rates = mount.guide_rates()
        except MountError as error:
            raise fail(
                f"the guide rates are needed for camera.plate_scale and the mount cannot say: "
                f"{error}; set mount.guide_rates in {config.source}"
            ) from None
    try:
        return guide_calibration(config, guide_rates=rates)
    except ConfigError as error:
        raise fail(str(error)) from None


def _lock(folder: Path) -> RunLock:
    """The run folder's lock: a second guider on the folder exits 2 naming the first."""
    try:
        return RunLock(folder).acquire()
    except RunFolderLocked as error:
        raise fail(str(error)) from None
    except OSError as error:
        raise fail(f"cannot write the guide log in run.folder = {folder}: {error}") from None


def _store(config: Config) -> Store:
    try:
        return Store(config.run.folder / "guide.sqlite", on_problem=say)
    except (OSError, sqlite3.Error) as error:
        raise fail(
            f"cannot write the guide log in run.folder = {config.run.folder}: {error}"
        ) from None


def _phd2_log(config: Config, settings: GuideSettings, opened: float) -> LivePHD2Log | None:
    """PHD2's guide log in the run folder (``run.phd2_log``) opened at the run's start
    (``opened``), or None (said why)."""
    if not config.run.phd2_log:
        return None
    logged = {
        "control": dataclasses.asdict(settings.control),
        "optics": dict(settings.optics),
        "max_shift": settings.max_shift,
    }
    try:
        log = LivePHD2Log(config.run.folder, logged, opened)
    except (InputError, OSError) as error:
        say(f"no PHD2 guide log: {error}")
        return None
    say(f"PHD2 guide log: {log.path}")
    return log


GuideConfig = Annotated[
    Path | None,
    typer.Option("--config", "-c", help="The observatory.toml (see `config init`)."),
]
Simulate = Annotated[
    bool,
    typer.Option(
        "--simulate",
        help="No hardware: a simulated camera saves frames into OUT/frames in real time and "
        "the simulated mount (drift, periodic error) is guided from them.",
    ),
]
Cadence = Annotated[
    float, typer.Option(min=0.2, help="With --simulate: seconds from one frame to the next.")
]
Out = Annotated[Path, typer.Option(help="With --simulate: the run folder (log, frames).")]
Phd2Port = Annotated[
    int | None,
    typer.Option(
        min=0,
        max=65535,
        help="Port of the PHD2-compatible server (default: run.phd2_port, 4400; 0: none).",
    ),
]
Host = Annotated[
    str | None,
    typer.Option(
        help="Address the PHD2-compatible server and the web monitor listen on "
        "(default: run.phd2_host and run.monitor_host, 127.0.0.1)."
    ),
]


def _parts(config: Path | None, simulate: bool, cadence: float, out: Path, told: list[str]):
    """The configuration, the run folder's lock, the mount, its calibration, and the
    simulated camera or None. The lock is taken before the mount is reached: a second
    guider on the folder never talks to the mount."""
    if not simulate:
        if config is None:
            raise fail("give --config observatory.toml (or --simulate to try without hardware)")
        settings = open_config(config)
        lock = _lock(settings.run.folder)
        mount = open_mount(settings, told.append)
        return settings, lock, mount, _calibration(settings, mount), None
    base = open_config(config) if config is not None else Config(source="--simulate")
    lock = _lock(out)  # before the simulation clears the folder of an earlier night
    parts = simulation(base, out, cadence)
    return parts.config, lock, parts.mount, parts.calibration, parts.camera


def guide(
    config: GuideConfig = None,
    watch: Watch = None,
    simulate: Simulate = False,
    cadence: Cadence = 5.0,
    out: Out = Path("runs/simulate"),
    phd2_port: Phd2Port = None,
    monitor_port: MonitorPort = None,
    host: Host = None,
    guide_camera: CameraOption = None,
) -> None:
    """Guide the mount from the science frames saved into the watched folder.

    Every frame is measured against the field's reference (the first frame,
    or the one kept from an earlier night); trusted shifts become pulses sent
    through the configured mount. Everything goes into RUN_FOLDER/guide.sqlite.
    Imaging programs (N.I.N.A., Ekos, SGP...) drive it as PHD2 on port 4400; the
    night's web page is on http://127.0.0.1:8400/ (--monitor-port).
    Stop with Ctrl-C.
    """
    told: list[str] = []
    settings, lock, mount, calibration, camera = _parts(config, simulate, cadence, out, told)
    store = _store(settings)
    exposing = None if simulate else camera_source(settings, guide_camera, say)
    source = exposing or folder_source(settings, None if simulate else watch, done=store.has_file)
    guide_settings = settings.guide_settings()
    guider = Guider(
        mount,
        calibration,
        store,
        ReferenceLibrary(settings.run.folder / "references"),
        guide_settings,
    )
    phd2_log = _phd2_log(settings, guide_settings, store.started or time.time())
    if phd2_log is not None:
        guider.events.subscribe(phd2_log)

    server = None
    try:
        with serving_monitor(guider.events, settings, monitor_port, host):
            for message in told:  # said before the guider listened to the mount
                guider.note(time.time(), message)
                say(message)
            guider.library.on_problem = lambda message: guider.note(time.time(), message, "warning")
            mount.on_event = lambda message: None  # the guider hears the mount from now on
            guider.events.subscribe(_console)
            port = settings.run.phd2_port if phd2_port is None else phd2_port
            name = "simulated mount" if simulate else settings.mount.backend
            server = serve_phd2(
                settings,
                guider,
                port,
                host or settings.run.phd2_host,
                say,
                name,
                phd2_port is not None,
                camera=exposing,
            )
            if exposing is not None:
                exposing.tell = lambda message: (guider.note(time.time(), message), say(message))
                what = f"every {settings.run.cadence:g} s" if settings.run.cadence else "in a row"
                say(f"exposing {exposing.camera.name}: {exposing.exposure:g} s {what}")
            where = "frames in" if exposing else "watching"
            say(f"{where} {source.folder} — log {store.path}; Ctrl-C to stop")
            if camera is not None:
                say(f"simulated camera: a frame every {cadence:g} s into {source.folder}")
                camera.start()
            guide_folder(
                guider,
                source,
                settle=settings.mount.settle,
                stop=stop_on_signals(),
                report=lambda arrival, step: say(_line(arrival, step)),
                tell=say,
                quiet=settings.run.quiet,
            )
    finally:
        if server is not None:
            server.close()
        if camera is not None:
            camera.stop()
        summary, ended = store.summary(), time.time()
        store.end_run(ended)  # the PHD2 log and its export close at the same time
        if phd2_log is not None:
            phd2_log.close(ended)
        mount.close()
        if exposing is not None:
            exposing.close()
        store.close()
        lock.release()
    rms = summary["rms_px"]
    told = (
        f", rms {rms:.3f} px (RA {summary['rms_ra_px']:.3f}, Dec {summary['rms_dec_px']:.3f}; "
        f"{summary['guided']} frames guided on)"
        if math.isfinite(rms)
        else ""
    )
    say(
        f"stopped: {summary['frames']} frame(s) measured, {summary['rejected']} of them not "
        f"trusted, {summary['unmeasured']} file(s) unreadable or skipped{told}; log {store.path}"
    )
