"""From a measured shift to guide pulses: PID, prediction, and the limits.

Each axis (RA, Dec) has its own control, in milliseconds of guide pulse. The
decision for a frame goes: reject outliers against recent history; during
pull-in after a new reference, correct most of the error at once; then either
predict the next frame's open-loop error (the default: `SmootherBank`, the
smoother that has predicted this night best lately) and cancel it, or use a PID
on the measured error; drop a predicted correction below the minimum move, a
fraction of the seeing measured on the night (and below the deadband; a predicted
one is sent ahead of a growing error, see `AxisControl._ahead`); in Dec, on a mount
with backlash, reverse only when the error on the other side is compelling (as
PHD2's Resist Switch) and add the backlash's take-up to a reversing pulse; clamp the
largest. What is requested, and what the mount really applied, are both kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from donutguide.guide.predictor import Predictor
from donutguide.guide.smoothers import SmootherBank
from donutguide.settings import DEC_GUIDING, ControlSettings

__all__ = ["DEC_GUIDING", "AxisControl", "AxisDecision", "ControlSettings", "Controller"]

LOST_GAP_S = 30.0  # s: a gap between frames beyond which the prediction counts it
CYCLES = 1.25  # periods held before the periodic fit is offered to the bank
HINDCAST = 10  # frames of its record it starts with


@dataclass(frozen=True)
class AxisDecision:
    """What one axis decided: the request, and why."""

    requested_ms: float
    mode: str
    clamped: bool = False
    note: str = ""


@dataclass
class AxisControl:
    """PID, prediction and limits for one axis."""

    index: int
    settings: ControlSettings
    integral: float = 0.0
    last_error: float | None = None
    applied_total: float = 0.0
    frames: int = 0
    held: float | None = None
    recent: list[float] = field(default_factory=list)
    predictor: Predictor = field(default_factory=Predictor)
    bank: SmootherBank = field(default_factory=SmootherBank)
    side: int = 0  # the direction of the last pulse sent (Dec reversals)
    times: list[float] = field(default_factory=list)  # the last frames' mid-exposure times
    against: int = 0  # frames in a row that asked to reverse it

    def __post_init__(self) -> None:
        self.predictor = Predictor(period=self.settings.pe_period)

    def reset(self) -> None:
        """A new reference: forget the integral, the history and the pull-in count."""
        self.integral, self.last_error, self.applied_total, self.frames = 0.0, None, 0.0, 0
        self.held = None
        self.recent.clear()
        self.predictor.reset()
        self.bank.reset()
        self.against = 0
        self.times.clear()

    def decide(
        self, error: float, t_mid: float, next_start: float, next_end: float, sigma: float = 0.0
    ) -> AxisDecision:
        """Decide the pulse (ms, signed) for a measured ``error`` (ms of pulse it equals),
        known to ``sigma`` ms."""
        s = self.settings
        uncorrected = error - self.applied_total
        outlier = self._outlier(uncorrected)
        if outlier:
            return AxisDecision(0.0, "held", note=outlier)
        self.bank.add(uncorrected, self._steps(t_mid))
        self.predictor.add(t_mid, uncorrected, sigma)
        self.bank.offer(*self._periodic(next_start, next_end))
        self.frames += 1
        if self.frames <= s.pull_in_frames:
            request, mode = -error, "pull-in"
        elif s.predictive and self.bank.ready():
            request, mode = self._predicted(1.0), "predictive"
            request = self._ahead(request)
            small = self._small(request)
            if small:
                return AxisDecision(0.0, mode, note=small)
        else:
            request, mode = self._pid(error), "pid"
        noise = s.noise_deadband * sigma if np.isfinite(sigma) else 0.0
        if mode != "predictive" and abs(error) < noise:
            return AxisDecision(
                0.0,
                mode,
                note=f"{error:+.0f} ms is within the measurement's noise (±{sigma:.0f} ms)",
            )
        return self._limit(request, mode)

    def applied(self, milliseconds: float) -> None:
        """Record what the mount really applied (signed ms)."""
        self.applied_total += milliseconds
        if milliseconds:
            self.side = 1 if milliseconds > 0 else -1

    def _pid(self, error: float) -> float:
        s, k = self.settings, self.index
        derivative = 0.0 if self.last_error is None else error - self.last_error
        self.last_error = error
        candidate = self.integral + error
        output = -(
            s.proportional[k] * error + s.integral[k] * candidate + s.derivative[k] * derivative
        )
        if abs(output) <= s.max_pulse_ms:  # anti-windup: no integration while saturated
            self.integral = candidate
        return output

    def _predicted(self, frames_ahead: float) -> float:
        """The pulse (ms) that cancels the error predicted ``frames_ahead`` frames on."""
        return -(self.bank.predict(frames_ahead) + self.applied_total)

    def _steps(self, t_mid: float) -> float:
        """Frame intervals since the last frame, when frames were lost for longer than
        `LOST_GAP_S` (else 1: at fast cadences the intervals vary with the pulses and a
        lost frame or two is short against the mount's own errors)."""
        self.times.append(t_mid)
        del self.times[:-21]
        if len(self.times) < 4 or self.times[-1] - self.times[-2] <= LOST_GAP_S:
            return 1.0
        interval = float(np.median(np.diff(self.times)))
        return (self.times[-1] - self.times[-2]) / interval if interval > 0 else 1.0

    def _periodic(self, start: float, end: float) -> tuple[float | None, np.ndarray | None]:
        """The periodic-error model's prediction over ``[start, end]``, when a period has
        been found and `CYCLES` of its cycles are held (else None), and, when it starts
        offering, its record: its errors on the last frames, each predicted from the ones
        before."""
        p = self.predictor
        if not p.found or p.times[-1] - p.times[0] < CYCLES * p.found or not p.ready():
            return None, None
        record = None if self.bank.other_frames else p.hindcast(HINDCAST, end - start)
        return p.predict(start, end), record

    def _small(self, request: float) -> str:
        """Why a predicted ``request`` is not sent, or '': below the minimum move (a
        fraction of the seeing measured), or a Dec reversal not yet compelling."""
        s, seeing = self.settings, self.bank.seeing
        if abs(request) < s.seeing_min_move * seeing:
            return f"{request:+.0f} ms is within the seeing (±{seeing:.0f} ms)"
        backlash = self.index == 1 and s.dec_backlash_ms > 0
        if not (backlash and self.side != 0 and request * self.side < 0):
            self.against = 0
            return ""
        self.against += 1
        if abs(request) >= s.dec_reversal * seeing or self.against >= 2:
            return ""
        return f"{request:+.0f} ms would reverse Dec: waiting for a second frame to agree"

    def _ahead(self, request: float) -> float:
        """A predicted request below the deadband, sent ahead of a growing error.

        Waiting for a steady drift to reach the deadband before correcting it would
        leave the stars trailing the lock position by half a deadband on average.
        Once the request is half the deadband and the error grows the same way, one
        deadband's pulse is sent: the stars then swing evenly about the lock position.
        """
        deadband = self.settings.deadband_ms
        if not 0.5 * deadband <= abs(request) < deadband:
            return request
        later = self._predicted(2.0)
        if later * request > 0 and abs(later) > abs(request):
            return math.copysign(deadband, request)
        return request

    def _limit(self, request: float, mode: str) -> AxisDecision:
        s = self.settings
        if self.index == 1 and s.dec_guiding != "both":
            allowed = {"north": request > 0, "south": request < 0}.get(s.dec_guiding, False)
            if not allowed:
                return AxisDecision(0.0, mode, note=f"Dec guiding {s.dec_guiding}: not sent")
        if abs(request) < s.deadband_ms:
            return AxisDecision(0.0, mode, note=f"{request:+.0f} ms is within the deadband")
        if self.index == 1 and s.dec_backlash_ms > 0 and self.side * request < 0:
            request += math.copysign(s.dec_backlash_ms, request)  # the play taken up first
            self.applied_total -= math.copysign(s.dec_backlash_ms, request)
        if abs(request) > s.max_pulse_ms:
            clamped = math.copysign(s.max_pulse_ms, request)
            return AxisDecision(clamped, mode, True, f"clamped from {request:+.0f} ms")
        return AxisDecision(request, mode)

    def _outlier(self, uncorrected: float) -> str:
        """A reason to hold this frame back, or ''."""
        s = self.settings
        if not self.bank.ready():
            return ""  # no model of the error yet: nothing to call an outlier
        deviation = uncorrected - self.bank.expected()
        scatter = max(self.bank.spread, 1e-9)
        if abs(deviation) <= max(s.outlier_factor * scatter, s.outlier_floor_ms):
            self.held = None
            return ""
        if self.held is not None and abs(uncorrected - self.held) <= max(
            s.outlier_factor * scatter, s.outlier_floor_ms
        ):
            self.held = None  # two frames agree: a real jump, accept it
            return ""
        self.held = uncorrected
        return f"jump of {deviation:+.0f} ms against the expected error: held back once"


@dataclass
class Controller:
    """Both axes together."""

    settings: ControlSettings = field(default_factory=ControlSettings)

    def __post_init__(self) -> None:
        self.axes = (AxisControl(0, self.settings), AxisControl(1, self.settings))

    def reset(self) -> None:
        for axis in self.axes:
            axis.reset()

    def decide(
        self, errors_ms, t_mid: float, next_start: float, next_end: float, sigmas_ms=(0.0, 0.0)
    ):
        """Decisions for (RA, Dec) given the errors in ms of pulse and their uncertainties."""
        return tuple(
            axis.decide(float(e), t_mid, next_start, next_end, float(s))
            for axis, e, s in zip(self.axes, np.asarray(errors_ms), sigmas_ms, strict=True)
        )
