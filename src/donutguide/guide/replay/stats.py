"""RMS as PHD2 states it, and the pulses sent, for one run or pooled over several.

PHD2's RMS of an axis is the standard deviation of its raw distances (the sample's,
``n - 1``: ``AxisStats::GetSigma`` in ``guiding_stats.cpp``); the total is the root of
the sum of both axes' squares. Frames measured while settling are left out, as PHD2
leaves them out of its own figures. Over several sections the variances are pooled
(each section about its own mean), so that a section's offset is not counted as error.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["FIRST_MINUTES", "Summary", "part", "summarise"]

FIRST_MINUTES = 10.0  # the start of a section, reported apart from the rest


@dataclass(frozen=True)
class Summary:
    """RMS (px and arcsec) and pulses of one controller over some frames."""

    frames: int
    rms_ra_px: float
    rms_dec_px: float
    rms_px: float
    rms_arcsec: float
    pulses: int
    pulse_seconds: float

    def as_dict(self) -> dict:
        """JSON-ready numbers (NaN where there were too few frames: None)."""
        return {
            k: (None if isinstance(v, float) and not np.isfinite(v) else v)
            for k, v in asdict(self).items()
        }


@dataclass(frozen=True)
class _Part:
    """The sums one part of a run contributes to a pooled RMS."""

    frames: int
    squares: tuple[float, float]  # sums of squared deviations from the part's own means
    pulses: int
    pulse_ms: float
    scale: float


def part(ra, dec, ra_ms, dec_ms, keep, scale: float) -> _Part:
    """The sums of the frames ``keep`` (a boolean mask) of one section's run."""
    ra, dec = np.asarray(ra)[keep], np.asarray(dec)[keep]
    squares = tuple(float(np.sum((v - v.mean()) ** 2)) if v.size else 0.0 for v in (ra, dec))
    sent = np.concatenate((np.asarray(ra_ms)[keep], np.asarray(dec_ms)[keep]))
    return _Part(
        int(ra.size), squares, int(np.count_nonzero(sent)), float(np.sum(np.abs(sent))), scale
    )


def summarise(parts: list[_Part]) -> Summary:
    """Pooled RMS and pulse totals of ``parts`` (arcsec at their frame-weighted scale)."""
    used = [p for p in parts if p.frames >= 2]
    dof = sum(p.frames - 1 for p in used)
    frames = sum(p.frames for p in parts)
    if dof < 1:
        ra = dec = float("nan")
    else:
        ra = float(np.sqrt(sum(p.squares[0] for p in used) / dof))
        dec = float(np.sqrt(sum(p.squares[1] for p in used) / dof))
    total = float(np.hypot(ra, dec))
    scale = sum(p.scale * p.frames for p in parts) / frames if frames else 0.0
    return Summary(
        frames=frames,
        rms_ra_px=ra,
        rms_dec_px=dec,
        rms_px=total,
        rms_arcsec=total * scale if scale > 0 else float("nan"),
        pulses=sum(p.pulses for p in parts),
        pulse_seconds=sum(p.pulse_ms for p in parts) / 1000.0,
    )
