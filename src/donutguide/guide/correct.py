"""From one trusted frame's error (the stars' distance from the lock position) to
pulses: the controller decides, the pulses pass the `Gate` to the mount, and each
axis's `Correction` says what was asked and what was done."""

from __future__ import annotations

import numpy as np

from donutguide.guide.calibration import Calibration
from donutguide.guide.control import AxisDecision, Controller
from donutguide.guide.events import Correction
from donutguide.guide.gate import Gate, Refused
from donutguide.mounts.base import Pulse

__all__ = ["correct", "px_per_ms", "sigmas_in_ms"]

_AXES = ("ra", "dec")


def px_per_ms(calibration: Calibration) -> np.ndarray:
    """Pixels of star motion per ms of pulse along RA and along Dec."""
    return np.hypot(calibration.matrix[0], calibration.matrix[1])


def sigmas_in_ms(calibration: Calibration, sigma: tuple[float, float]) -> np.ndarray:
    """Uncertainties (x, y px, independent) as those of the RA and Dec pulses (ms)."""
    inverse = np.linalg.inv(calibration.matrix)
    return np.sqrt(np.square(inverse) @ np.square(np.nan_to_num(np.asarray(sigma, float))))


def correct(
    controller: Controller,
    calibration: Calibration,
    gate: Gate,
    error: tuple[float, float],
    timing: tuple[float, float, float],
    sigma: tuple[float, float] = (0.0, 0.0),
) -> tuple[tuple[AxisDecision, ...], tuple[Pulse | None, ...], tuple[Correction, ...]]:
    """Decide and send the pulses for ``error``, the stars' distance (x, y px) from the
    lock position in a trusted frame, known to ``sigma`` (x, y px); ``timing`` is the
    frame's start, its exposure and the cadence (s). Returns the decisions, the pulses
    (None where none was needed) and what each axis did. An error that is not finite
    is refused (`Refused`) before the controller hears of it."""
    t_start, exposure, cadence = timing
    if not all(np.isfinite(error)):
        msg = f"refused to correct an error of ({error[0]}, {error[1]}) px: not a finite number"
        raise Refused(msg)
    errors = calibration.to_mount(error)
    next_start = t_start + cadence
    decisions = controller.decide(
        errors,
        t_start + 0.5 * exposure,
        next_start,
        next_start + exposure,
        sigmas_in_ms(calibration, sigma),
    )
    limits = gate.limits()
    for name, decision in zip(_AXES, decisions, strict=True):  # both pass, or neither goes
        if decision.requested_ms != 0.0:
            gate.check(name, decision.requested_ms, limits, "guide")
    scale = px_per_ms(calibration)
    pulses, corrections = [], []
    for axis, (name, decision) in enumerate(zip(_AXES, decisions, strict=True)):
        pulse = None
        if decision.requested_ms != 0.0:
            pulse = gate.pulse(name, decision.requested_ms, source="guide")
        if pulse is not None:
            controller.axes[axis].applied(pulse.direction.sign * pulse.applied_ms)
        pulses.append(pulse)
        corrections.append(_correction(name, decision, pulse, float(scale[axis])))
    return tuple(decisions), tuple(pulses), tuple(corrections)


def _correction(axis: str, decision: AxisDecision, pulse: Pulse | None, scale: float):
    """What one axis decided and what the mount did with it (``scale``: px per ms)."""
    notes = (decision.note, pulse.note if pulse else "")
    return Correction(
        axis=axis,
        mode=decision.mode,
        requested_ms=decision.requested_ms,
        sent_ms=abs(decision.requested_ms) if pulse is not None and pulse.sent else 0.0,
        applied_ms=pulse.applied_ms if pulse else 0.0,
        direction=pulse.direction.value if pulse else "",
        clamped=bool(decision.clamped),
        note="; ".join(n for n in notes if n),
        guide_px=decision.requested_ms * scale,
    )
