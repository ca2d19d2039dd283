"""The guiding assistant on a simulated night: guide output off, then North and South.

The night's mount and camera (`donutguide.night.rig`) run unguided for a while; each
frame's shift from the first is put along the mount axes by the calibration. Then Dec is
pulsed North and South (`donutguide.guide.backlash_test`). The truth the simulator knows
(polar error, periodic error, gear play) comes back beside the assessment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from donutguide.guide.assist import Assessment, assess
from donutguide.guide.backlash_test import BacklashError, measure_backlash
from donutguide.mounts.base import Direction
from donutguide.night import Night, rig
from donutguide.reference import Reference

__all__ = ["SimulatedAssist", "assist_simulated", "truth_of"]

_SETTLE = 0.5  # s after a pulse before the next exposure
_PULSE_MS = 500.0  # each pulse of the backlash test (PHD2's smallest)


@dataclass(frozen=True)
class SimulatedAssist:
    """The assessment of a simulated night and what the simulator put in."""

    assessment: Assessment
    truth: dict = field(default_factory=dict)
    backlash_problem: str = ""
    rates: tuple[float, float] = (0.0, 0.0)  # px per ms of RA and Dec pulse


def truth_of(night: Night) -> dict:
    """The polar error (arcmin), periodic error (px, s) and Dec play (ms) of ``night``."""
    m = night.mount
    drift_px_min = m.drift_dec / 60.0 / night.plate_scale
    cos_dec = math.cos(math.radians(m.declination))
    periodic = m.periodic
    return {
        "polar_error_arcmin": 3.8197 * abs(drift_px_min) * night.plate_scale / cos_dec,
        "pe_amplitude_px": (periodic.amplitude if periodic else m.pe_amplitude) / night.plate_scale,
        "pe_period_s": periodic.period if periodic else m.pe_period,
        "backlash_ms": m.gear.play_ms if m.gear is not None else m.backlash_ms,
    }


def assist_simulated(night: Night, minutes: float, *, backlash_steps: int = 12) -> SimulatedAssist:
    """Run the assistant on ``night``: ``minutes`` unguided, then the backlash test."""
    mount, camera, calibration = rig(night)
    per_ms = np.linalg.norm(calibration.matrix, axis=0)  # px per ms along RA, Dec
    first, _ = camera.expose()
    reference = Reference(first.data, max_shift=80.0)

    def position() -> tuple[float, np.ndarray]:
        frame, truth = camera.expose()
        shift = reference.measure(frame.data)
        if not shift.ok:
            return truth["start"], np.full(2, np.nan)
        return truth["start"], calibration.to_mount((shift.x, shift.y)) * per_ms

    samples = []
    while mount.now < minutes * 60.0:
        samples.append(position())
    times = np.array([t for t, _ in samples])
    axes = np.array([along for _, along in samples])
    good = np.isfinite(axes).all(axis=1)
    times, axes = times[good], axes[good]
    drift_ms_per_s = np.polyfit(times, axes[:, 1] / per_ms[1], 1)[0]
    fresh, fresh_truth = camera.expose()  # the backlash test starts from where the star is
    reference = Reference(fresh.data, max_shift=80.0)

    def step(direction: Direction, ms: float) -> tuple[float, float]:
        mount.pulse_guide(direction, ms)
        mount.now += ms / 1000.0 + _SETTLE
        t, along = position()
        if not np.isfinite(along).all():
            msg = f"a frame of the backlash test could not be measured (at {t:.0f} s)"
            raise BacklashError(msg)
        return t - fresh_truth["start"], float(along[1] / per_ms[1])

    backlash, problem = None, ""
    try:
        backlash = measure_backlash(
            step, pulse_ms=_PULSE_MS, steps=backlash_steps, drift_per_s=drift_ms_per_s
        )
    except BacklashError as error:
        problem = str(error)
    assessment = assess(
        times,
        axes[:, 0],
        axes[:, 1],
        plate_scale=night.plate_scale,
        declination=night.mount.declination,
        exposure=night.exposure,
        backlash=backlash,
    )
    rates = (float(per_ms[0]), float(per_ms[1]))
    return SimulatedAssist(assessment, truth_of(night), problem, rates)
