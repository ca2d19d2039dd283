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

from donutguide.mounts.base import (
    Direction,
    Mount,
    MountBase,
    MountError,
    MountNotice,
    MountRefused,
    Pulse,
)

__all__ = ["ReconnectingMount"]


class ReconnectingMount(MountBase):
    """Wraps a backend opened by ``open_mount()``; reopens it after a failure.

    Parameters
    ----------
    open_mount : callable() -> Mount
        Builds and connects the backend; raises `MountError` when it cannot.
    backoff : (float, float)
        First and longest wait between reconnection attempts, seconds.
    on_event : callable(str) or None
        Told, in words, when the mount is lost and when it is back, and what its driver
        says (`relay`); the listener (`listen`) is told the same as `MountNotice`.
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

    def news(self) -> list[str]:
        """What the backend's driver said since last time; never reconnects."""
        return self.backend.news() if self.backend is not None else []

    def notify(self, notice: MountNotice) -> None:
        """Tell ``on_event`` the notice's words, and the listener the notice."""
        self.on_event(notice.message)
        super().notify(notice)

    def start(self) -> bool:
        """Connect if the mount can be reached now; else say so, and try again later."""
        if self._backend() is not None:
            return True
        self.lost_at = self.clock()
        message = f"mount not reachable: {self.problem}; measuring, and trying again"
        self.notify(MountNotice(message, "lost"))
        return False

    def close(self) -> None:
        if self.backend is not None:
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
        return self._ask("guide_rates", lambda backend: backend.guide_rates())

    def declination(self) -> float | None:
        return self._ask("declination", lambda backend: backend.declination())

    def pier_side(self) -> str:
        return self._ask("pier_side", lambda backend: backend.pier_side())

    def is_pulse_guiding(self) -> bool:
        return bool(self._ask("is_pulse_guiding", lambda b: b.is_pulse_guiding(), False))

    def wait_pulses(self, timeout_s: float) -> bool:
        """Wait for running pulses to end (True at once when the mount is away)."""
        backend = self._backend()
        if backend is None:
            return True
        try:
            return backend.wait_pulses(timeout_s)
        except MountError as error:
            self._lose(error)
            return True

    def _ask(self, name: str, read: Callable[[Mount], object], fallback=None):
        """A backend reading (``read(backend)``), or the last one known while it is away."""
        backend = self._backend()
        if backend is not None:
            try:
                value = read(backend)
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
            self.notify(MountNotice(f"mount connected: {self.backend}"))
        else:
            away = now - self.lost_at
            self.notify(MountNotice(f"mount reconnected after {away:.0f} s away", "back", away))
        self.lost_at, self.problem, self._wait = None, "", self.backoff[0]
        return self.backend

    def _lose(self, error: MountError) -> None:
        backend, self.backend = self.backend, None
        if backend is not None:
            try:
                backend.close()
            except MountError:
                pass
        now = self.clock()
        self.problem = str(error)
        if self.lost_at is None:
            self.lost_at = now
            message = f"mount lost: {error}; guiding goes on measuring, no pulses sent"
            self.notify(MountNotice(message, "lost"))
        self._next_try = now + self._wait
