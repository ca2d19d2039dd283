"""The web monitor: the night at a glance in any browser, live or from a run's log.

`Monitor` serves a running guider (a subscriber of its `EventBus`); `replay`
turns a finished run's ``guide.sqlite`` into the same page's state, served by
`MonitorServer`. Everything the page needs ships in this package (``assets/``).
"""

from donutguide.serve.monitor.live import Monitor
from donutguide.serve.monitor.replay import find_log, replay
from donutguide.serve.monitor.server import MonitorServer
from donutguide.serve.monitor.state import MonitorState, state_label

__all__ = ["Monitor", "MonitorServer", "MonitorState", "find_log", "replay", "state_label"]
