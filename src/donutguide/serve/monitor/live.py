"""The monitor of a running guider: its event stream drained into the page's state."""

from __future__ import annotations

import threading

from donutguide.guide.events import EventBus
from donutguide.serve.monitor.server import MonitorServer
from donutguide.serve.monitor.state import MonitorState

__all__ = ["Monitor"]


class Monitor:
    """A web monitor subscribed to a guider's `EventBus`.

    The guider publishes into this monitor's own bounded queue and never waits:
    when the monitor falls behind, the oldest events are dropped and counted
    (the page shows how many). One thread moves events from the queue into the
    `MonitorState`; the server's threads serve it.

    Parameters
    ----------
    bus : EventBus
        The guider's event stream.
    host, port : str, int
        Where to listen (127.0.0.1 unless told; port 0 picks a free one).
    title : str
        What the page calls this run.
    plate_scale : float or None
        Arcseconds per pixel, for the page's arcsecond view.
    queue_size : int
        Events held for the monitor before the oldest are dropped.
    """

    def __init__(
        self,
        bus: EventBus,
        *,
        host: str = "127.0.0.1",
        port: int = 8400,
        title: str = "",
        plate_scale: float | None = None,
        queue_size: int = 10_000,
    ):
        self.state = MonitorState(mode="live", title=title, plate_scale=plate_scale)
        self.server = MonitorServer(self.state, host=host, port=port)  # may raise OSError
        self._subscription = bus.queue(queue_size)  # only once there is a server
        self._stopping = threading.Event()
        self._pump = threading.Thread(target=self._drain, name="monitor-events", daemon=True)

    @property
    def url(self) -> str:
        return self.server.url

    def start(self) -> Monitor:
        self.server.start()
        self._pump.start()
        return self

    def _drain(self) -> None:
        while not self._stopping.is_set():
            event = self._subscription.get(timeout=0.5)
            if event is None:
                continue
            self.state.dropped = self._subscription.dropped
            try:
                self.state.apply(event)
            except Exception as error:  # a page that cannot show one event shows the rest
                name = type(event).__name__
                self.state.note(f"the monitor could not show a {name}: {error}", "error")

    def stop(self) -> None:
        """Unsubscribe, stop the thread and the server (the port is released)."""
        self._stopping.set()
        self._subscription.close()
        if self._pump.is_alive():
            self._pump.join()
        self.server.stop()

    def __enter__(self) -> Monitor:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
