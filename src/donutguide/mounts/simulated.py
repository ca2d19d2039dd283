"""A simulated mount: drift, periodic error, flexure, backlash, imperfect pulses.

Beyond the plain model (one sine and its second harmonic, backlash as milliseconds lost
at each Dec reversal), a night may ask for a worm error of several harmonics drifting in
phase (`donutguide.sim.periodic.PeriodicError`) and a Dec gear with play and stiction
(`donutguide.sim.gear.Gear`).

Time is the simulation's own (seconds, from `now`), not the wall clock: the
mount is told when things happen. Pointing errors are offsets on the sky in
arcseconds: ``ra`` is along the RA direction on the sky (already times cos
dec), ``dec`` along Dec. A West pulse moves the pointing by +ra, North by +dec.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from donutguide.mounts.base import SIDEREAL_ARCSEC_PER_S, Direction, MountBase, Pulse
from donutguide.sim.gear import Gear, GearPlay
from donutguide.sim.periodic import PeriodicError

__all__ = ["MountModel", "SimulatedMount"]


@dataclass(frozen=True)
class MountModel:
    """How the simulated mount misbehaves.

    Parameters
    ----------
    drift_ra, drift_dec : float
        Steady drift (polar misalignment), arcsec per hour.
    pe_amplitude : float
        Periodic error in RA, arcsec (half of peak to peak).
    pe_period : float
        Its period, seconds (the worm period).
    pe_phase : float
        Its phase, radians.
    pe_harmonic : float
        Amplitude of the second harmonic, as a fraction of the first.
    flexure_ra, flexure_dec : float
        Slow flexure, arcsec per hour squared.
    backlash_ms : float
        Dec backlash: milliseconds of pulse lost at each reversal.
    rate_error : float
        Fractional error of the real guide rate (0.05 = 5 % fast).
    min_pulse_ms : float
        Pulses shorter than this are not applied.
    guide_rate : float
        Nominal guide rate, fraction of sidereal, both axes.
    declination : float
        Declination of the target, degrees.
    periodic : PeriodicError or None
        A further RA periodic error (several harmonics, wandering phase).
    gear : Gear or None
        Dec gear play and stiction (instead of, or beside, ``backlash_ms``).
    """

    drift_ra: float = 0.0
    drift_dec: float = 0.0
    pe_amplitude: float = 0.0
    pe_period: float = 480.0
    pe_phase: float = 0.0
    pe_harmonic: float = 0.0
    flexure_ra: float = 0.0
    flexure_dec: float = 0.0
    backlash_ms: float = 0.0
    rate_error: float = 0.0
    min_pulse_ms: float = 0.0
    guide_rate: float = 0.5
    declination: float = 30.0
    periodic: PeriodicError | None = None
    gear: Gear | None = None


@dataclass
class _Running:
    start: float
    duration: float
    rate: float  # arcsec per second, signed
    issued: float | None = None  # when it was sent, if it starts moving later


@dataclass
class SimulatedMount(MountBase):
    """A mount following `MountModel`; tell it the time with `now`."""

    model: MountModel = field(default_factory=MountModel)
    now: float = 0.0
    side: str = "west"
    _pulses: dict = field(default_factory=lambda: {"ra": [], "dec": []})
    _last_dec_sign: int = 0
    _play: GearPlay | None = None

    def __post_init__(self) -> None:
        if self.model.gear is not None:
            self._play = GearPlay(self.model.gear)

    def guide_rates(self) -> tuple[float, float]:
        return self.model.guide_rate, self.model.guide_rate

    def declination(self) -> float:
        return self.model.declination

    def pier_side(self) -> str:
        return self.side

    def flip(self) -> None:
        """A meridian flip: the other side of the pier (the camera turns 180°)."""
        self.side = "east" if self.side == "west" else "west"

    def is_pulse_guiding(self) -> bool:
        return any(
            (p.start if p.issued is None else p.issued) <= self.now < p.start + p.duration
            for axis in self._pulses.values()
            for p in axis
        )

    def wait_pulses(self, timeout_s: float) -> bool:
        """Wait for the running pulses: the simulation's time moves to their end (at most
        ``timeout_s`` on); True when none runs then."""
        ends = [p.start + p.duration for axis in self._pulses.values() for p in axis]
        running = [end for end in ends if end > self.now]
        if running:
            self.now = min(max(running), self.now + timeout_s)
        return not self.is_pulse_guiding()

    def pulse_guide(self, direction: Direction, duration_ms: float) -> Pulse:
        """Apply a pulse from `now`; a new pulse on an axis cuts the one still running."""
        model = self.model
        if duration_ms < model.min_pulse_ms:
            return Pulse(
                direction, duration_ms, 0.0, f"below the {model.min_pulse_ms:g} ms minimum"
            )
        applied = duration_ms
        if direction.axis == "dec" and self._last_dec_sign not in (0, direction.sign):
            applied = max(0.0, duration_ms - model.backlash_ms)
        if direction.axis == "dec":
            self._last_dec_sign = direction.sign
        running = self._pulses[direction.axis]
        cut = False
        for pulse in running:
            if self.now < pulse.start + pulse.duration:
                pulse.duration = max(0.0, self.now - pulse.start)
                cut = True
        rate = model.guide_rate * SIDEREAL_ARCSEC_PER_S * (1.0 + model.rate_error)
        if direction.axis == "ra":  # on the sky, a step in RA is shortened by cos(dec)
            rate *= math.cos(math.radians(model.declination))
        start, moving = self.now, applied
        if direction.axis == "dec" and self._play is not None:
            if cut:
                self._play.cut(self.now)
            delay, moving = self._play.take(direction.sign, applied, self.now)
            start += delay
            applied = moving
        running.append(_Running(start, moving / 1000.0, direction.sign * rate, self.now))
        note = "" if applied == duration_ms else f"{duration_ms - applied:.0f} ms taken by backlash"
        return Pulse(direction, duration_ms, applied, note)

    def error(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pointing offset (ra, dec) in arcsec on the sky at time(s) ``t``."""
        m = self.model
        t = np.asarray(t, dtype=float)
        hours = t / 3600.0
        phase = 2 * math.pi * t / m.pe_period + m.pe_phase
        ra = m.drift_ra * hours + m.flexure_ra * hours**2
        ra = ra + m.pe_amplitude * (np.sin(phase) + m.pe_harmonic * np.sin(2 * phase + 0.7))
        if m.periodic is not None:
            ra = ra + m.periodic.at(t)
        dec = m.drift_dec * hours + m.flexure_dec * hours**2
        ra = ra + self._moved("ra", t)
        dec = dec + self._moved("dec", t)
        return ra, dec

    def _moved(self, axis: str, t: np.ndarray) -> np.ndarray:
        total = np.zeros_like(t)
        for pulse in self._pulses[axis]:
            total += pulse.rate * np.clip(t - pulse.start, 0.0, pulse.duration)
        return total
