"""A whole simulated night: the same mount and sky, unguided and then guided.

Used by ``donutguide demo``. The camera renders each exposure from the mount's
true pointing error; the guider sees only the frames. Positions are the
measured star motion relative to the first frame, as in the paper's Fig. 10.
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from donutguide.guide.calibration import Calibration
from donutguide.guide.loop import Guider
from donutguide.guide.references import ReferenceLibrary
from donutguide.guide.store import Store
from donutguide.mounts.simulated import MountModel, SimulatedMount
from donutguide.reference import Reference
from donutguide.settings import ControlSettings, GuideSettings
from donutguide.sim.gear import Gear
from donutguide.sim.gusts import Gusts
from donutguide.sim.periodic import PeriodicError
from donutguide.sim.seeing import Atmosphere
from donutguide.sources.simulated import SimulatedCamera, Sky

__all__ = ["NIGHTS", "Night", "NightResult", "rig", "simulate_night"]


@dataclass(frozen=True)
class Night:
    """A night to simulate: mount, sky, camera cadence and length, and the image motion
    that is not the mount's (``motion``: seeing's tip-tilt, wind gusts)."""

    name: str
    mount: MountModel
    sky: Sky = field(default_factory=Sky)
    exposure: float = 20.0
    readout: float = 5.0
    hours: float = 2.5
    plate_scale: float = 1.0
    angle: float = 30.0
    seed: int = 1
    motion: tuple = ()


NIGHTS = {
    # the paper's NGTS-P drift (3.8 px/h) with a +-1 px, 8-minute periodic error
    "default": Night(
        "default",
        MountModel(
            drift_dec=3.8,
            drift_ra=1.0,
            pe_amplitude=1.0,
            pe_period=480.0,
            pe_harmonic=0.15,
            backlash_ms=150.0,
            rate_error=0.05,
            min_pulse_ms=5.0,
            declination=35.0,
        ),
        # a 5-min cloud passing (0.5 % of the light, which the stars still measure) with a
        # thick minute in it (0.05 %: nothing to measure, frames refused)
        Sky(
            fwhm=3.0,
            fwhm_wander=0.05,
            clouds=((4320.0, 4380.0, 0.0005), (4200.0, 4500.0, 0.005)),
        ),
    ),
    # the paper's NITES on-sky test: +-6 px periodic error with a 4-minute period
    "nites": Night(
        "nites",
        MountModel(
            drift_dec=6.0,
            drift_ra=2.0,
            pe_amplitude=6.0,
            pe_period=240.0,
            pe_harmonic=0.1,
            backlash_ms=200.0,
            rate_error=-0.05,
            min_pulse_ms=10.0,
            declination=20.0,
        ),
        Sky(fwhm=3.5, fwhm_wander=0.05),
        exposure=30.0,
        readout=5.0,
        hours=3.5,
    ),
    # what real nights on a small telescope have: 2.5" seeing's tip-tilt on 0.2 m, gusts,
    # a worm error of four harmonics wandering in phase, 5' of polar error, Dec gear play
    "small": Night(
        "small",
        MountModel(
            drift_dec=70.0,
            drift_ra=15.0,
            rate_error=0.05,
            min_pulse_ms=20.0,
            declination=20.0,
            flexure_dec=4.0,
            periodic=PeriodicError(amplitude=3.5, period=638.0, phase_walk=0.5, seed=5),
            gear=Gear(play_ms=1500.0, stiction_ms=30.0),
        ),
        Sky(fwhm=2.5, fwhm_wander=0.1),
        exposure=2.0,
        readout=0.5,
        hours=1.0,
        motion=(Atmosphere(seeing=2.5, aperture=0.2, seed=5), Gusts(per_hour=15.0, seed=5)),
    ),
}


@dataclass
class NightResult:
    """Positions of the stars, frame by frame, with and without guiding."""

    night: Night
    times: dict = field(default_factory=dict)
    positions: dict = field(default_factory=dict)
    rejected: dict = field(default_factory=dict)
    truth: dict = field(default_factory=dict)

    def summary(self) -> dict:
        out = {"night": self.night.name}
        for run, xy in self.positions.items():
            good = np.isfinite(xy).all(axis=1)
            x, y = xy[good, 0], xy[good, 1]
            out[f"{run}_rms_x_px"] = float(np.sqrt(np.mean(x**2)))
            out[f"{run}_rms_y_px"] = float(np.sqrt(np.mean(y**2)))
            out[f"{run}_rms_px"] = float(np.sqrt(np.mean(x**2 + y**2)))
            out[f"{run}_ptp_x_px"] = float(np.ptp(x))
            out[f"{run}_ptp_y_px"] = float(np.ptp(y))
            out[f"{run}_frames"] = int(xy.shape[0])
            out[f"{run}_rejected"] = int(self.rejected.get(run, 0))
            true = self.truth[run]
            out[f"{run}_true_rms_px"] = float(np.sqrt(np.mean(np.sum(true**2, axis=1))))
        out["frames"] = out.get("guided_frames", 0)
        out["rejected"] = out.get("guided_rejected", 0)
        return out


def _camera(night: Night, mount: SimulatedMount) -> SimulatedCamera:
    return SimulatedCamera(
        mount,
        plate_scale=night.plate_scale,
        angle=night.angle,
        exposure=night.exposure,
        readout=night.readout,
        sky=night.sky,
        seed=night.seed,
        motion=night.motion,
    )


def _unguided(night: Night, frames: int, progress) -> tuple:
    camera = _camera(night, SimulatedMount(night.mount))
    first, truth0 = camera.expose()
    reference = Reference(first.data, max_shift=60.0)
    times, xy, true, rejected = [], [], [], 0
    for _ in range(frames - 1):
        frame, truth = camera.expose()
        shift = reference.measure(frame.data)
        rejected += not shift.ok
        times.append(truth["start"])
        xy.append((shift.x, shift.y) if shift.ok else (math.nan, math.nan))
        true.append((truth["x"] - truth0["x"], truth["y"] - truth0["y"]))
        progress()
    return np.array(times), np.array(xy), np.array(true), rejected


def rig(night: Night) -> tuple[SimulatedMount, SimulatedCamera, Calibration]:
    """The night's simulated mount and camera, and the calibration a guider would use."""
    mount = SimulatedMount(night.mount)
    calibration = Calibration.from_optics(
        plate_scale=night.plate_scale,
        angle=night.angle,
        guide_rates=mount.guide_rates(),
        declination=mount.declination(),
        pier_side=mount.pier_side(),
    )
    return mount, _camera(night, mount), calibration


def _guided(night: Night, frames: int, folder: Path, control: ControlSettings, progress) -> tuple:
    mount, camera, calibration = rig(night)
    store = Store(folder / "guide.sqlite")
    references = folder / "references"
    shutil.rmtree(references, ignore_errors=True)  # a simulated night starts afresh
    library = ReferenceLibrary(references)
    settings = GuideSettings(
        control=control,
        cadence=night.exposure + night.readout,
        optics={"plate_scale": night.plate_scale, "camera": "simulated camera"},
    )
    guider = Guider(mount, calibration, store, library, settings)
    times, xy, true, rejected, truth0 = [], [], [], 0, None
    for _ in range(frames):
        frame, truth = camera.expose()
        step = guider.step(frame, truth["start"], night.exposure)
        if truth0 is None:
            truth0 = truth
            progress()
            continue
        shift = step.shift
        good = shift is not None and shift.ok
        rejected += not good
        times.append(truth["start"])
        xy.append((shift.x, shift.y) if good else (math.nan, math.nan))
        true.append((truth["x"] - truth0["x"], truth["y"] - truth0["y"]))
        progress()
    store.close()
    return np.array(times), np.array(xy), np.array(true), rejected


def simulate_night(
    night: Night,
    folder: Path,
    *,
    control: ControlSettings | None = None,
    progress=lambda: None,
    runs: tuple[str, ...] = ("unguided", "guided"),
) -> NightResult:
    """Run the night unguided and guided; the guided log goes to ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    frames = int(night.hours * 3600.0 / (night.exposure + night.readout))
    result = NightResult(night)
    for run in runs:
        if run == "unguided":
            times, xy, true, rejected = _unguided(night, frames, progress)
        else:
            times, xy, true, rejected = _guided(
                night, frames, folder, control or ControlSettings(), progress
            )
        result.times[run], result.positions[run] = times, xy
        result.truth[run], result.rejected[run] = true, rejected
    return result


def with_plain_pid(control: ControlSettings | None = None) -> ControlSettings:
    """The original deployment's plain PID: P 0.7/0.5, I 0.02, no prediction."""
    return replace(control or ControlSettings(), predictive=False)
