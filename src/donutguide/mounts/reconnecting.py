"""A mount that survives its server going away: reconnect with back-off, never queue.

While the mount is unreachable a pulse is not sent and is reported as not
applied (the guider logs it and keeps measuring); nothing is kept to be sent
later, so no stale corrections fire when the mount comes back. Reconnection is
tried at the next call once the back-off has passed: 1 s, then doubling up to
a minute. The last pointing facts (declination, pier side, guide rates) are
remembered so the guider can go on deciding while the mount is away.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from donutguide.mounts.base import Direction, Mount, MountError, MountRefused, Pulse

__all__ = ["ReconnectingMount"]


class ReconnectingMount:
    """Wraps a backend opened by ``open_mount()``; reopens it after a failure.

    Parameters
    ----------
    open_mount : callable() -> Mount
        Builds and connects the backend; raises `MountError` when it cannot.
    backoff : (float, float)
        First and longest wait between reconnection attempts, seconds.
    on_event : callable(str) or None
        Told, in words, when the mount is lost and when it is back.
    clock : callable() -> float
        Monotonic seconds (for tests).
    """

    def __init__(
        self,
        open_mount: Callable[[], Mount],
        *,
        backoff: tuple[float, float] = (1.0, 60.0),
        on_event: Callable[[str], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.open_mount, self.backoff, self.clock = open_mount, backoff, clock
        self.on_event = on_event or (lambda message: None)
        self.backend: Mount | None = None
        self.lost_at: float | None = None
        self.problem = ""
        self._wait = backoff[0]
        self._next_try = 0.0
        self._known: dict = {}
        self.connections = 0  # grows at every (re)connection: the mount may have moved meanwhile

    @property
    def available(self) -> bool:
        """Whether a backend is connected (trying to reconnect if it is time)."""
        return self._backend() is not None

    def connect(self) -> ReconnectingMount:
        """Open the backend now; raise `MountError` if it cannot be reached."""
        self.backend = self.open_mount()
        self.connections += 1
        return self

    def check(self) -> int:
        """Reconnect now if the mount is away and it is time; return `connections`."""
        self._backend()
        return self.connections

    def relay(self) -> None:
        """Tell (``on_event``) the warnings and errors the driver gave since last time,
        where the backend reports them (`IndiMount.news`); never reconnects."""
        backend = self.backend
        if backend is None or not hasattr(backend, "news"):
            return
        for text in backend.news():
            self.on_event(f"the mount's driver says: {text}")

    def start(self) -> bool:
        """Connect if the mount can be reached now; else say so, and try again later."""
        if self._backend() is not None:
            return True
        self.lost_at = self.clock()
        self.on_event(f"mount not reachable: {self.problem}; measuring, and trying again")
        return False

    def close(self) -> None:
        if self.backend is not None and hasattr(self.backend, "close"):
            self.backend.close()
        self.backend = None

    def pulse_guide(self, direction: Direction, duration_ms: float) -> Pulse:
        backend = self._backend()
        if backend is None:
            return Pulse(direction, duration_ms, 0.0, f"not sent: {self.problem}", sent=False)
        try:
            return backend.pulse_guide(direction, duration_ms)
        except MountRefused as error:
            return Pulse(direction, duration_ms, 0.0, f"refused by the mount: {error}")
        except MountError as error:
            self._lose(error)
            return Pulse(direction, duration_ms, 0.0, f"not sent: {error}", sent=False)

    def guide_rates(self) -> tuple[float, float]:
        return self._ask("guide_rates")

    def declination(self) -> float:
        return self._ask("declination")

    def pier_side(self) -> str:
        return self._ask("pier_side")

    def is_pulse_guiding(self) -> bool:
        return bool(self._ask("is_pulse_guiding", False))

    def wait_pulses(self, timeout_s: float) -> bool:
        """Wait for running pulses to end (True at once when the mount is away)."""
        backend = self._backend()
        if backend is None or not hasattr(backend, "wait_pulses"):
            return True
        try:
            return backend.wait_pulses(timeout_s)
        except MountError as error:
            self._lose(error)
            return True

    def _ask(self, name: str, fallback=None):
        """A backend reading, or the last one known while the mount is away."""
        backend = self._backend()
        if backend is not None:
            try:
                value = getattr(backend, name)()
            except MountRefused:
                raise  # it answered: it is there, it just cannot tell
            except MountError as error:
                self._lose(error)
            else:
                self._known[name] = value
                return value
        if name in self._known:
            return self._known[name]
        if fallback is not None:
            return fallback
        raise MountError(
            f"the mount is unreachable and its {name.replace('_', ' ')} unknown: {self.problem}"
        )

    def _backend(self) -> Mount | None:
        if self.backend is not None:
            return self.backend
        now = self.clock()
        if now < self._next_try:
            return None
        try:
            self.backend = self.open_mount()
        except MountError as error:
            self.problem = str(error)
            self._next_try = now + self._wait
            self._wait = min(2.0 * self._wait, self.backoff[1])
            return None
        self.connections += 1
        if self.lost_at is None:
            self.on_event(f"mount connected: {self.backend}")
        else:
            self.on_event(f"mount reconnected after {now - self.lost_at:.0f} s away")
        self.lost_at, self.problem, self._wait = None, "", self.backoff[0]
        return self.backend

    def _lose(self, error: MountError) -> None:
        backend, self.backend = self.backend, None
        if backend is not None and hasattr(backend, "close"):
            try:
                backend.close()
            except MountError:
                pass
        now = self.clock()
        self.problem = str(error)
        if self.lost_at is None:
            self.lost_at = now
            self.on_event(f"mount lost: {error}; guiding goes on measuring, no pulses sent")
        self._next_try = now + self._wait
