"""Predicting one axis's open-loop error a frame ahead, with a bank of smoothers.

The error a mount would have unguided (the measured error less the corrections
already applied) is seeing (frame to frame, unpredictable) on top of slower errors
(drift, its changes, periodic error, wind). How much of each a night holds is not
known beforehand and changes through the night, so no single gain suits it: a high
one chases the seeing, a low one lags the mount. The bank runs, side by side, level
smoothers of gains from 0.03 to 1 per frame, each with and without a trend (the drift,
whose slow changes the trend follows), and quadratics and cubics through the last
few frames (the drift's curvature); every frame, each is scored by the error of the
prediction it made for that frame (the mean of its squared errors, each weighed by 0.99
to the power of its age: a memory of ~100 frames in which no frame, not even the first,
weighs more than a newer one), and the prediction sent is their mean weighted by a
steep inverse power of those scores: in effect the smoother that has predicted this
night best lately, blended near ties.
Only frames up to now are used.

A model from elsewhere (the periodic-error fit of `Predictor`) may join the bank: it
offers (`offer`) its prediction for the next frame, and when it starts, its record (its
errors on the last frames held, each predicted from the frames before it only); it is
scored by the mean of its squared errors, recent ones weighing more, so that a newcomer's
few count fully and it weighs at once, and only while, it predicts this night better than
the smoothers do (at a cadence that samples a period a few times, the smoothers cannot
follow the periodic error, and waiting for the fit to prove itself on new frames costs
most of a cycle).

It also says what it cannot predict: ``seeing``, the typical error of the best
prediction lately (seeing and whatever else moves faster than a frame or two), which
sets the controller's minimum move.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["SmootherBank"]

_GAINS = np.array([0.03, 0.06, 0.1, 0.15, 0.2, 0.3, 0.45, 0.6, 0.8, 1.0])
# each gain twice: level only, and level and trend (its trend gain critically damped)
_ALPHA = np.concatenate([_GAINS, _GAINS])
_BETA = np.concatenate([np.zeros(_GAINS.size), _GAINS**2 / (2.0 - _GAINS) / 2.0])
# and, for drift's curvature, quadratics through the last 5, 8 and 12 frames and cubics
# through the last 7 and 10, extended one frame on (fixed weights, frames taken as
# evenly spaced)
_CURVES = ((2, 5), (2, 8), (2, 12), (3, 7), (3, 10))
_SPANS = tuple(span for _, span in _CURVES)


def _curve_weights(degree: int, span: int, ahead: float = 1.0) -> np.ndarray:
    """Weights on the last ``span`` values (oldest first) giving the least-squares
    polynomial of ``degree`` through them, extended ``ahead`` steps past the last."""
    x = np.arange(span, dtype=float)
    design = np.stack([x**d for d in range(degree + 1)], axis=1)
    at = span - 1.0 + ahead
    return np.array([at**d for d in range(degree + 1)]) @ np.linalg.pinv(design)


_QUADRATICS = tuple(_curve_weights(d, n) for d, n in _CURVES)
_LOST = 1.5  # frame intervals since the last frame beyond which frames were lost
_MEMORY = 0.99  # per frame: the last ~100 frames' errors score a smoother
_POWER = 8.0  # how steeply a worse score loses weight
_START = int(np.argmin(np.abs(_ALPHA - 0.5)))  # used alone until scores mean something
WARM_FRAMES = 5  # frames before the scores are used
OTHER_FRAMES = 2  # frames the other model's record must hold before it weighs


@dataclass
class SmootherBank:
    """Level-and-trend smoothers of one axis's open-loop error, scored on the night."""

    level: np.ndarray = field(default_factory=lambda: np.zeros(_ALPHA.size))
    trend: np.ndarray = field(default_factory=lambda: np.zeros(_ALPHA.size))
    score: np.ndarray = field(default_factory=lambda: np.zeros(_ALPHA.size))
    frames: int = 0
    last: float = 0.0
    offered: float = math.nan  # the other model's prediction for the next frame
    other_score: float = math.inf
    other_frames: int = 0  # frames the other model has been scored on
    other_memory: float = 0.0  # the sum of the weights of its score's errors
    recent: list = field(default_factory=list)  # the last values, for the quadratics
    curved: np.ndarray = field(default_factory=lambda: np.full(len(_SPANS), np.nan))
    curved_score: np.ndarray = field(default_factory=lambda: np.full(len(_SPANS), np.inf))
    memory: float = 0.0  # the sum of the weights of the smoothers' scores' errors
    curved_memory: np.ndarray = field(default_factory=lambda: np.zeros(len(_SPANS)))

    def reset(self) -> None:
        """Forget everything (a new reference)."""
        self.level[:] = self.trend[:] = self.score[:] = 0.0
        self.frames, self.last = 0, 0.0
        self.offered, self.other_score, self.other_frames = math.nan, math.inf, 0
        self.other_memory = self.memory = 0.0
        self.curved_memory[:] = 0.0
        self.recent.clear()
        self.curved[:], self.curved_score[:] = np.nan, np.inf

    def offer(self, prediction: float | None, record=None) -> None:
        """The other model's prediction for the next frame (None: it has none), and, when
        it starts offering, ``record``: its errors on the last frames, each predicted from
        the frames before it only (its honest record so far; None: none)."""
        self.offered = math.nan if prediction is None else float(prediction)
        if self.other_frames or not math.isfinite(self.offered) or record is None:
            return
        for error in np.asarray(record, float):
            self._score_other_error(float(error))

    def ready(self) -> bool:
        """Whether the scores have seen enough frames to choose between smoothers."""
        return self.frames > WARM_FRAMES

    def expected(self) -> float:
        """The error predicted for the frame about to be added."""
        return self.predict(1.0) if self.frames else 0.0

    def add(self, value: float, steps: float = 1.0) -> None:
        """Record the open-loop error ``value`` of a new frame, ``steps`` frame intervals
        after the last (more than 1.5 after frames were lost: the curves, which take
        frames as evenly spaced, start again, and the trends are extended that far)."""
        lost = steps > _LOST
        if lost:
            self.recent.clear()
            self.curved[:], self.curved_score[:] = np.nan, np.inf
        if self.frames == 0:
            self.level[:] = value
        else:
            ahead = self.level + self.trend * (steps if lost else 1.0)
            miss = value - ahead
            squared = miss * miss
            self.memory = _MEMORY * self.memory + 1.0 if self.frames > 1 else 1.0
            self.score = self.score + (squared - self.score) / self.memory
            self.level = ahead + _ALPHA * miss
            self.trend = self.trend + _ALPHA * _BETA * miss
            self._score_other(value)
            self._score_curved(value)
        self.last = value
        self.frames += 1
        self.recent.append(value)
        del self.recent[: -max(_SPANS)]
        values = np.array(self.recent)
        self.curved = np.array(
            [w @ values[-w.size :] if values.size >= w.size else np.nan for w in _QUADRATICS]
        )

    def _score_other(self, value: float) -> None:
        if not math.isfinite(self.offered):
            self.other_score, self.other_frames, self.other_memory = math.inf, 0, 0.0
            return
        self._score_other_error(value - self.offered)

    def _score_other_error(self, error: float) -> None:
        """The other model's score: the mean of its squared errors, each weighed by
        ``_MEMORY`` to the power of its age (the newest errors of a newcomer count fully)."""
        if not self.other_frames:
            self.other_score, self.other_memory = 0.0, 0.0
        self.other_memory = _MEMORY * self.other_memory + 1.0
        self.other_score += (error * error - self.other_score) / self.other_memory
        self.other_frames += 1

    def _curved_ahead(self, frames_ahead: float) -> np.ndarray:
        """The curves' predictions ``frames_ahead`` frames after the last value."""
        if frames_ahead == 1.0:
            return self.curved
        values = np.array(self.recent)
        return np.array([_curve_weights(d, n, frames_ahead) @ values[-n:] for d, n in _CURVES])

    def _score_curved(self, value: float) -> None:
        squared = (value - self.curved) ** 2
        fresh = ~np.isfinite(self.curved_score)
        self.curved_memory = np.where(fresh, 1.0, _MEMORY * self.curved_memory + 1.0)
        known = np.where(fresh, 0.0, self.curved_score)
        blended = known + (squared - known) / self.curved_memory
        self.curved_score = np.where(np.isfinite(self.curved), blended, np.inf)

    def _other_counts(self) -> bool:
        return math.isfinite(self.offered) and self.other_frames >= OTHER_FRAMES

    def weights(self) -> np.ndarray:
        """Each smoother's share of the prediction (summing to 1)."""
        if not self.ready():
            w = np.zeros(_ALPHA.size)
            w[_START] = 1.0
            return w
        floor = 1e-12 * (1.0 + float(np.max(self.score)))
        w = ((self.score + floor) / (float(np.min(self.score)) + floor)) ** -_POWER
        return w / w.sum()

    def predict(self, frames_ahead: float = 1.0) -> float:
        """The error predicted ``frames_ahead`` frames after the last one added (the other
        model's, when it weighs, is its prediction for the next frame)."""
        own = self.level + self.trend * frames_ahead
        if not self.ready():
            return float(self.weights() @ own)
        scores, values = [self.score], [own]
        if len(self.recent) >= max(_SPANS) and np.all(np.isfinite(self.curved_score)):
            scores.append(self.curved_score)
            values.append(self._curved_ahead(frames_ahead))
        if self._other_counts():
            scores.append([self.other_score])
            values.append([self.offered])
        scores, values = np.concatenate(scores), np.concatenate(values)
        floor = 1e-12 * (1.0 + float(np.max(scores)))
        w = ((scores + floor) / (float(np.min(scores)) + floor)) ** -_POWER
        return float(w @ values / w.sum())

    @property
    def seeing(self) -> float:
        """What the bank cannot predict: the typical error of its best prediction lately
        (0 until it has scored a frame)."""
        return self.spread if math.isfinite(self.spread) else 0.0

    @property
    def spread(self) -> float:
        """The typical error of the best smoother's predictions lately."""
        if self.frames <= 1:
            return math.inf
        best = float(np.min(self.score))
        return math.sqrt(min(best, self.other_score) if self._other_counts() else best)
