"""A stand-in guider for the server's unit tests: it records what it was asked and
publishes the events a guider would."""

from __future__ import annotations

from donutguide.guide import events as ev
from donutguide.guide.settle import Settle
from donutguide.serve.control import ControlError

__all__ = ["FakeControl"]


class FakeControl:
    """Answers the `Control` calls from plain attributes; actions publish on ``bus``."""

    def __init__(self, bus: ev.EventBus):
        self.bus = bus
        self.app_state = "Guiding"
        self.calls: list[tuple] = []
        self.is_paused = False
        self.lock = (127.5, 127.5)
        self.mode = "Auto"
        self.output = True
        self.params = {"ra": {"Proportional": 0.7}, "dec": {"Proportional": 0.5}}
        self.is_connected = True

    def state(self) -> str:
        return self.app_state

    def connected(self) -> bool:
        return self.is_connected

    def set_connected(self, connected: bool) -> None:
        self.is_connected = connected

    def guide(self, settle: Settle, recalibrate: bool) -> None:
        self.calls.append(("guide", settle, recalibrate))
        self.bus.publish(ev.SettleBegin(settle.pixels, settle.time, settle.timeout))

    def dither(self, amount: float, ra_only: bool, settle: Settle) -> None:
        if self.app_state != "Guiding":
            raise ControlError(f"cannot dither while {self.app_state}: not guiding")
        self.calls.append(("dither", amount, ra_only, settle))
        self.bus.publish(ev.Dithered(amount / 2, -amount / 2, ra_only))

    def loop(self) -> None:
        self.calls.append(("loop",))

    def stop(self) -> None:
        self.calls.append(("stop",))
        self.bus.publish(ev.StateChanged("stopped", "guiding"))
        self.app_state = "Stopped"

    def paused(self) -> bool:
        return self.is_paused

    def set_paused(self, paused: bool) -> None:
        self.is_paused = paused

    def settling(self) -> bool:
        return False

    def lock_position(self):
        return self.lock

    def set_lock_position(self, x: float, y: float, exact: bool) -> None:
        self.lock = (x, y)

    def star_position(self):
        return self.lock

    def calibrated(self) -> bool:
        return True

    def clear_calibration(self) -> None:
        self.calls.append(("clear_calibration",))

    def flip_calibration(self) -> None:
        self.calls.append(("flip_calibration",))

    def dec_guide_mode(self) -> str:
        return self.mode

    def set_dec_guide_mode(self, mode: str) -> None:
        self.mode = mode

    def output_enabled(self) -> bool:
        return self.output

    def set_output_enabled(self, enabled: bool) -> None:
        self.output = enabled

    def algo_params(self, axis: str) -> dict[str, float]:
        return dict(self.params[axis])

    def set_algo_param(self, axis: str, name: str, value: float) -> None:
        if name not in self.params[axis]:
            raise ControlError(f"no parameter {name}")
        self.params[axis][name] = value

    def pixel_scale(self):
        return 1.24

    def exposure_ms(self) -> int:
        return 2000

    def frame_size(self):
        return (256, 256)

    def search_region(self) -> int:
        return 50

    def profile_name(self) -> str:
        return "observatory.toml"

    def equipment(self) -> dict[str, str]:
        return {"camera": "watched folder", "mount": "simulated"}
