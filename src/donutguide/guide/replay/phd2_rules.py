"""PHD2's two default guide algorithms, re-implemented from PHD2's rules.

RA: *Hysteresis* (``guide_algorithm_hysteresis.cpp``): the move is
``aggression * ((1 - hysteresis) * input + hysteresis * last move)``, and nothing
below the minimum move (which then also counts as the last move). PHD2's defaults:
hysteresis 0.1, aggression 0.7, minimum move 0.2 px.

Dec: *Resist Switch* (``guide_algorithm_resistswitch.cpp``): it keeps the last 10
inputs; it corrects only on the side it is on, and switches side only when at least
3 more of the inputs above the minimum move point the new way and the newest three
sum to more than the oldest three; with *FastSwitch*, an input beyond three minimum
moves on the other side switches at once. PHD2's defaults: aggression 100 %,
FastSwitch on, minimum move 0.2 px.

Both take and return distances in pixels, signed as PHD2 signs them.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

__all__ = ["Hysteresis", "ResistSwitch", "algorithm_of", "defaults"]

_HISTORY = 10


def _sign(x: float) -> int:
    return int(x > 0) - int(x < 0)


@dataclass
class Hysteresis:
    """PHD2's Hysteresis algorithm for one axis."""

    hysteresis: float = 0.1
    aggression: float = 0.7
    min_move: float = 0.2
    last_move: float = 0.0

    def reset(self) -> None:
        """Forget the last move (PHD2 does on a new guiding start)."""
        self.last_move = 0.0

    def result(self, distance: float) -> float:
        """The guide distance (px) for a raw ``distance`` (px)."""
        move = self.aggression * (
            (1.0 - self.hysteresis) * distance + self.hysteresis * self.last_move
        )
        if abs(distance) < self.min_move:
            move = 0.0
        self.last_move = move
        return move


@dataclass
class ResistSwitch:
    """PHD2's Resist Switch algorithm for one axis (Dec)."""

    aggression: float = 1.0
    min_move: float = 0.2
    fast_switch: bool = True
    side: int = 0
    history: deque = field(default_factory=lambda: deque([0.0] * _HISTORY, maxlen=_HISTORY))

    def reset(self) -> None:
        """An empty history and no side yet."""
        self.history = deque([0.0] * _HISTORY, maxlen=_HISTORY)
        self.side = 0

    def result(self, distance: float) -> float:
        """The guide distance (px) for a raw ``distance`` (px)."""
        self.history.append(distance)
        return self.aggression * distance if self._allowed(distance) else 0.0

    def _allowed(self, distance: float) -> bool:
        if abs(distance) < self.min_move:
            return False
        if (
            self.fast_switch
            and _sign(distance) != self.side
            and abs(distance) > 3.0 * self.min_move
        ):
            self.side = 0
            self.history = deque([0.0] * (_HISTORY - 3) + [distance] * 3, maxlen=_HISTORY)
        votes = sum(_sign(h) for h in self.history if abs(h) > self.min_move)
        if self.side == 0 or self.side == -_sign(votes):
            if abs(votes) < 3:
                return False
            values = list(self.history)
            oldest, newest = sum(values[:3]), sum(values[-3:])
            if abs(newest) <= abs(oldest):
                return False
            self.side = _sign(votes)
        return self.side == _sign(distance)


def algorithm_of(facts: dict):
    """The PHD2 algorithm a log header describes (``facts``: `LogSection.ra_algorithm` or
    ``dec_algorithm``), or None when it is not Hysteresis or Resist Switch."""
    name = str(facts.get("name", "")).lower().replace(" ", "")
    min_move = float(facts.get("min_move", 0.2))
    if name == "hysteresis":
        return Hysteresis(
            float(facts.get("hysteresis", 0.1)), float(facts.get("aggression", 0.7)), min_move
        )
    if name == "resistswitch":
        return ResistSwitch(
            float(facts.get("aggression", 1.0)), min_move, bool(facts.get("fast_switch", True))
        )
    return None


def defaults(min_moves: tuple[float, float]) -> tuple[Hysteresis, ResistSwitch]:
    """PHD2's default algorithms (RA Hysteresis 0.1 / 0.7, Dec Resist Switch 100 % with
    FastSwitch) with the given minimum moves (px; non-finite: PHD2's default 0.2)."""
    ra, dec = (m if math.isfinite(m) and m > 0 else 0.2 for m in min_moves)
    return Hysteresis(0.1, 0.7, ra), ResistSwitch(1.0, dec, True)
