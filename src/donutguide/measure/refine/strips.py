"""The projections' answer again from their strips, with an uncertainty that holds.

A projection correlates every star of the reference with every star of the frame:
in a crowded field the products of different stars near the peak pull it by
several times what the noise gives, and the projections' sigma from the noise
alone (`AxisReference.refine`) misses it. The frame's strips of rows (for x) and
blocks of columns (for y), each correlated with the reference's same sky only and
summed, leave most of those products out: a Newton step from the projections'
shift on their summed correlation's slope and curvature finds the shift to a
fraction of the error (a sixth of it in the benchmark's crowded field). The
strips' scatter about it gives its uncertainty (a cluster-robust sandwich, each
strip's score scaled up by its leverage, as the pixels' fit does), whatever the
error's cause. Broad donuts span strips: their answer is then the less precise,
and how far it lies from the projections' beyond its own uncertainty still says
how far those misfit.

The reference's strips are made again with their edges moved by the whole-pixel
shift across, so that each holds the sky its frame strip holds: a star cut by a
strip's edge is cut the same way in both. Strips that reach past the reference's
edge are left out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import fft

from donutguide.measure.clean.projections import Projections
from donutguide.measure.coarse.correlate import frequencies, taper
from donutguide.measure.refine.common_sky import overlap
from donutguide.measure.statistics import sandwich

__all__ = ["StripAnswer", "on_strips"]

_EDGE = 8  # px: taper at each end of a strip, as on the common sky
_MIN_STRIPS = 4  # fewer strips give no scatter worth the name
_STEPS = 2  # Newton steps: the second moves the answer by well under its sigma


@dataclass(frozen=True)
class StripAnswer:
    """The shift along one axis from the strips (px) and its one-sigma error."""

    shift: float
    sigma: float
    strips: float = float("inf")  # how many strips carry it, in effect (Kish's number)

    def misfit(self, shift: float) -> float:
        """How far ``shift`` lies from this answer beyond what its error explains (px)."""
        apart = shift - self.shift
        return float(np.sqrt(max(apart * apart - self.sigma * self.sigma, 0.0)))


def on_strips(
    reference: Projections, frame: Projections, shift: tuple[float, float], lowpass
) -> tuple[StripAnswer | None, StripAnswer | None]:
    """The strips' answer along x and along y from the projections' ``shift``; None along
    an axis with too few strips (or too little in them) to tell."""
    whole = (int(np.rint(shift[0])), int(np.rint(shift[1])))
    answers = []
    for axis in (0, 1):
        across, along = whole[1 - axis], whole[axis]
        strips = _moved_strips(reference, axis, across)
        answer = None
        if strips is not None:
            first, ours = strips
            theirs = (frame.strips_x if axis == 0 else frame.strips_y)[first : first + len(ours)]
            seen_reference, seen_frame = overlap(ours.shape[1], along)
            pair = _Spectra.of(ours[:, seen_reference], theirs[:, seen_frame], lowpass)
            answer = None if pair is None else pair.refine(shift[axis] - along)
            if answer is not None:
                answer = StripAnswer(along + answer.shift, answer.sigma, answer.strips)
        answers.append(answer)
    return answers[0], answers[1]


def _moved_strips(projections: Projections, axis: int, offset: int):
    """The reference's strips (axis 0: of rows; 1: blocks of columns) whose edges are
    moved back by ``offset`` lines, background taken out: (index of the first, strips).

    Strip ``k`` of the frame holds lines ``[k s, (k + 1) s)``; the reference's
    sky there lies ``offset`` lines earlier. Each is the reference's own strip with
    the ``|offset|`` lines at one end taken out and those past the other end put
    in, so the cost is in proportion to the shift. None when fewer than
    `_MIN_STRIPS` lie within the reference.
    """
    if axis == 0:
        strips, strip, level = projections.strips_x, projections.strip_height, projections.level_x
    else:
        strips, strip, level = projections.strips_y, projections.block_width, projections.level_y
    lines = projections.pixels.shape[axis]
    first = max(0, -(-offset // strip))
    last = min(strips.shape[0], (lines + offset) // strip)
    if last - first < _MIN_STRIPS:
        return None
    count = last - first
    starts = np.arange(first, last)[:, None] * strip
    rows, cols, excess = projections.corrections
    line, other = (rows, cols) if axis == 0 else (cols, rows)
    now = (line + offset) // strip - first  # the moved strip each repaired pixel is in
    if abs(offset) >= strip:  # little of each strip stays: the moved strips summed anew
        moved = _line_sums(projections, axis, starts - offset + np.arange(strip), level)
        keep = (now >= 0) & (now < count)
        np.add.at(moved, (now[keep], other[keep]), -excess[keep])
        return first, moved
    moved = strips[first:last].copy()
    if offset == 0:
        return first, moved
    # lines that come in at one end of each strip, and those that go out at the other
    coming, going = (starts, starts + strip) if offset > 0 else (starts + strip, starts)
    reach = np.arange(abs(offset)) - max(offset, 0)
    came, went = np.split(
        _line_sums(projections, axis, np.vstack((coming, going)) + reach, level), 2
    )
    moved += came - went
    # a repaired pixel that changes strip: its excess was taken from its own strip only
    own = line // strip - first
    for index, sign in ((own, 1.0), (now, -1.0)):
        keep = (own != now) & (index >= 0) & (index < count)
        np.add.at(moved, (index[keep], other[keep]), sign * excess[keep])
    return first, moved


def _line_sums(projections: Projections, axis: int, lines: np.ndarray, level) -> np.ndarray:
    """Sums over each row of ``lines`` (strips, lines) of those rows (axis 0) or columns
    of the reference, less its sky and background: (strips, length along)."""
    count, each = lines.shape
    taken = np.take(projections.pixels, lines.ravel(), axis=axis)
    if axis == 1:  # each column a row: numpy sums across rows far faster than along them
        taken = np.ascontiguousarray(taken.T)
    sums = taken.reshape(count, each, -1).sum(axis=1, dtype=np.float64)
    sums -= projections.sky.group_sums(axis, lines) + each * level
    return sums


@dataclass(frozen=True)
class _Spectra:
    """Each strip's cross-power spectrum, low-passed, with its frequencies and weights."""

    cross: np.ndarray  # (strips, frequencies)
    omega: np.ndarray
    weight: np.ndarray

    @classmethod
    def of(cls, ours: np.ndarray, theirs: np.ndarray, lowpass) -> _Spectra | None:
        """The spectra of ``theirs`` on ``ours`` (strips, length); None when too short."""
        length = ours.shape[1]
        if length < 4 * _EDGE:
            return None
        # no padding: the steps are taken within a pixel of the shift, where the tapered
        # ends cannot wrap around into the correlation
        size = fft.next_fast_len(length, real=True)
        omega, weight, low = frequencies(size, lowpass)
        window = taper(length, _EDGE)
        spectra = [
            fft.rfft((s - (s @ window / window.sum())[:, None]) * window, size, axis=1)
            for s in (ours, theirs)
        ]
        return cls(np.conj(spectra[0]) * spectra[1] * low, omega, weight)

    def refine(self, start: float) -> StripAnswer | None:
        """Newton steps from ``start`` on the strips' summed correlation; None when its
        curvature there is not that of a peak."""
        shift = start
        for _ in range(_STEPS):
            at = self.cross * np.exp(1j * self.omega * shift)
            slopes = -(at.imag @ (self.weight * self.omega))  # each strip's, at the shift
            curvatures = at.real @ (self.weight * self.omega**2)  # and minus its curvature
            total = float(curvatures.sum())
            if not (total > 0 and np.all(np.isfinite(slopes))):
                return None
            step = float(slopes.sum()) / total
            shift += step
        # the scores where the last step ended: theirs less the step's share
        scores = (slopes - curvatures * step)[:, None]
        leverage = (curvatures / total)[:, None]
        variance = sandwich(np.array([[1.0 / total]]), scores, 1, leverage=leverage)
        carried = np.clip(curvatures, 0.0, None)
        return StripAnswer(
            shift,
            float(np.sqrt(variance[0, 0])),
            total**2 / max(float(carried @ carried), 1e-300),
        )
