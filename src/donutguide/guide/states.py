"""The guider's states and the one table of what may change them.

``waiting`` (guiding asked, no reference yet) -> ``pull-in`` (a few frames after a
new reference) -> ``guiding``; ``looping`` and ``stopped`` measure and log but send
nothing. Pause is not a state: as in PHD2 it is a flag beside the state (a paused
guider keeps its state and sends nothing until resumed).

Every change goes through `next_state` with its `Cause`. A pair missing from
`TRANSITIONS` is illegal and raises `IllegalTransition`: only a request to guide
leads out of ``stopped`` or ``looping``, so no frame (a faint first frame of a new
key, a new reference) starts guiding unasked.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from donutguide.errors import DonutguideError

__all__ = [
    "TRANSITIONS",
    "Cause",
    "GuiderState",
    "IllegalTransition",
    "StateMachine",
    "next_state",
]


class IllegalTransition(DonutguideError):
    """A cause that cannot change the guider's state from where it is."""


class GuiderState(enum.Enum):
    """Where the guider is (pause is a flag beside it, `StateMachine.paused`)."""

    WAITING = "waiting"
    PULL_IN = "pull-in"
    GUIDING = "guiding"
    LOOPING = "looping"
    STOPPED = "stopped"

    @property
    def corrects(self) -> bool:
        """Whether guiding is asked for: frames are corrected once there is a reference."""
        return self in (GuiderState.WAITING, GuiderState.PULL_IN, GuiderState.GUIDING)


class Cause(enum.Enum):
    """What may change the state: a request from outside, or what a frame showed."""

    GUIDE = "guiding asked for, with a reference"
    GUIDE_BEFORE_REFERENCE = "guiding asked for before any reference"
    LOOP = "looping asked for"
    STOP = "stop asked for"
    REFERENCE = "a new reference taken"
    FAINT = "a new key whose first frame is too faint to be a reference"
    PULLED_IN = "the pull-in frames done"
    MOUNT_BACK = "the mount reconnected"


_W, _P, _G, _L, _S = (
    GuiderState.WAITING,
    GuiderState.PULL_IN,
    GuiderState.GUIDING,
    GuiderState.LOOPING,
    GuiderState.STOPPED,
)
_C = Cause
TRANSITIONS: dict[tuple[GuiderState, Cause], GuiderState] = {
    # (from, cause): to
    (_W, _C.GUIDE): _W,
    (_W, _C.GUIDE_BEFORE_REFERENCE): _W,
    (_W, _C.REFERENCE): _P,
    (_W, _C.FAINT): _W,
    (_P, _C.GUIDE): _P,
    (_P, _C.REFERENCE): _P,
    (_P, _C.FAINT): _W,
    (_P, _C.PULLED_IN): _G,
    (_P, _C.MOUNT_BACK): _P,
    (_G, _C.GUIDE): _G,
    (_G, _C.REFERENCE): _P,
    (_G, _C.FAINT): _W,
    (_G, _C.MOUNT_BACK): _P,
    (_L, _C.GUIDE): _P,
    (_L, _C.GUIDE_BEFORE_REFERENCE): _W,
    (_L, _C.REFERENCE): _L,
    (_L, _C.FAINT): _L,
    (_S, _C.GUIDE): _P,
    (_S, _C.GUIDE_BEFORE_REFERENCE): _W,
    (_S, _C.REFERENCE): _S,
    (_S, _C.FAINT): _S,
    **{(state, _C.LOOP): _L for state in GuiderState},
    **{(state, _C.STOP): _S for state in GuiderState},
}
"""Every legal (state, cause) and the state it leads to (often the same one)."""


def next_state(state: GuiderState, cause: Cause) -> GuiderState:
    """The state ``cause`` leads to from ``state``; `IllegalTransition` when none."""
    try:
        return TRANSITIONS[state, cause]
    except KeyError:
        msg = f"{cause.value} cannot change the guider's state while {state.value}"
        raise IllegalTransition(msg) from None


@dataclass
class StateMachine:
    """The guider's state and its pause flag; changed only by `fire`, `pause`, `resume`."""

    state: GuiderState = GuiderState.WAITING
    paused: bool = False

    @property
    def label(self) -> str:
        """What the logs and the events call it: ``"paused"`` while paused, else the state."""
        return "paused" if self.paused else self.state.value

    def fire(self, cause: Cause) -> tuple[str, str]:
        """Apply ``cause``; the labels before and after."""
        before = self.label
        self.state = next_state(self.state, cause)
        if self.state is GuiderState.STOPPED:
            self.paused = False  # a stopped guider has nothing paused
        return before, self.label

    def pause(self) -> tuple[str, str]:
        """Raise the pause flag (not while stopped: there is nothing to pause)."""
        before = self.label
        if self.state is not GuiderState.STOPPED:
            self.paused = True
        return before, self.label

    def resume(self) -> tuple[str, str]:
        """Lower the pause flag."""
        before = self.label
        self.paused = False
        return before, self.label
