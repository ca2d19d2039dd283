"""The guider driven from outside, on a simulated mount and camera: dithers move the
mount and the lock, settling is judged on the frames, stop and pause send nothing."""

from __future__ import annotations

import math
import threading
from dataclasses import replace

import numpy as np
import pytest

from donutguide.guide import Calibration, Guider, GuiderState, Store
from donutguide.guide import events as ev
from donutguide.guide.references import ReferenceLibrary
from donutguide.guide.remote import GuiderControl, RemoteError
from donutguide.guide.settle import Settle
from donutguide.mounts import MountModel, SimulatedMount
from donutguide.settings import ControlSettings, GuideSettings
from donutguide.sources import SimulatedCamera


class Rig:
    """A guider on a simulated night, its remote control, and every event published."""

    def __init__(self, folder, control: ControlSettings | None = None):
        self.mount = SimulatedMount(MountModel(drift_dec=20.0, drift_ra=10.0, declination=30.0))
        self.camera = SimulatedCamera(
            self.mount, angle=20.0, exposure=10.0, readout=2.0, substeps=2, seed=3
        )
        calibration = Calibration.from_optics(
            plate_scale=1.0, angle=20.0, guide_rates=self.mount.guide_rates(), declination=30.0
        )
        self.guider = Guider(
            self.mount,
            calibration,
            Store(folder / "guide.sqlite"),
            ReferenceLibrary(folder / "references"),
            GuideSettings(control or ControlSettings(), cadence=12.0),
        )
        self.events: list[ev.Event] = []
        self.guider.events.subscribe(self.events.append)
        self.control = GuiderControl(self.guider, seed=1, wait=30.0, clock=lambda: self.mount.now)
        self.truths: list[dict] = []

    def frames(self, count: int) -> None:
        for _ in range(count):
            frame, truth = self.camera.expose()
            self.guider.step(frame, truth["start"], self.camera.exposure)
            self.truths.append(truth)

    def ask(self, action, *args):
        """Call ``action`` from another thread while the loop takes frames; its result."""
        outcome: dict = {}

        def call():
            try:
                outcome["result"] = action(*args)
            except Exception as error:
                outcome["error"] = error

        thread = threading.Thread(target=call)
        thread.start()
        while thread.is_alive():
            self.frames(1)
            thread.join(timeout=0.05)
        if "error" in outcome:
            raise outcome["error"]
        return outcome.get("result")

    def of(self, kind):
        return [e for e in self.events if isinstance(e, kind)]

    def pulses_since(self, count: int) -> int:
        frames = self.of(ev.FrameMeasured)[count:]
        return sum(1 for f in frames for c in f.corrections if c.sent_ms > 0)


@pytest.fixture
def rig(tmp_path):
    return Rig(tmp_path)


def test_a_dither_moves_the_mount_at_once_and_the_frames_settle_at_the_new_lock(rig):
    rig.frames(12)
    assert rig.control.state() == "Guiding"
    rig.ask(rig.control.dither, 5.0, False, Settle(pixels=1.0, time=20.0, timeout=200.0))
    dithered = rig.of(ev.Dithered)[-1]
    offset = np.array([dithered.dx, dithered.dy])
    assert 0.1 < np.hypot(*offset) <= 5.0 * math.sqrt(2)
    rig.frames(8)
    first = rig.truths[0]
    true = np.array([rig.truths[-1]["x"] - first["x"], rig.truths[-1]["y"] - first["y"]])
    assert true == pytest.approx(offset, abs=0.3)  # the stars really are at the new lock
    done = rig.of(ev.SettleDone)
    assert [d.status for d in done] == [0]
    settling = rig.of(ev.Settling)
    assert settling[-1].time >= 20.0 and settling[-1].distance <= 1.0  # in range, as PHD2
    assert {s.settle_time for s in settling} == {20.0}  # the settle time asked for
    assert rig.of(ev.SettleBegin)[-1].pixels == 1.0
    assert rig.control.lock_position() == pytest.approx((127.5 + offset[0], 127.5 + offset[1]))


def test_dithers_are_from_the_original_lock_and_back_to_it_on_a_new_reference(rig):
    rig.frames(10)
    offsets = []
    for _ in range(6):
        rig.ask(rig.control.dither, 3.0, True, Settle(1.5, 0.0, 100.0))
        offsets.append(np.array([rig.guider.lock_offset.dx, rig.guider.lock_offset.dy]))
        rig.frames(2)
    assert max(np.hypot(*o) for o in offsets) <= 3.0  # RA only: within the amount, no walk
    axes = rig.guider.calibration.matrix / np.linalg.norm(rig.guider.calibration.matrix, axis=0)
    for o in offsets:
        assert np.linalg.solve(axes, o)[1] == pytest.approx(0.0, abs=1e-9)


def test_dither_every_n_frames_without_an_imaging_program(tmp_path):
    rig = Rig(tmp_path, replace(ControlSettings(), dither_every=4, dither_amount=2.0))
    rig.frames(30)
    assert len(rig.of(ev.Dithered)) >= 3
    assert all(d.status == 0 for d in rig.of(ev.SettleDone))


def test_stop_loop_and_pause_measure_without_sending_a_pulse(rig):
    rig.frames(8)
    for action, state in ((rig.control.stop, "Stopped"), (rig.control.loop, "Looping")):
        rig.ask(action)
        assert rig.control.state() == state
        before = len(rig.of(ev.FrameMeasured))
        rig.frames(4)
        assert rig.pulses_since(before) == 0 and len(rig.of(ev.FrameMeasured)) == before + 4
    rig.ask(rig.control.guide, Settle(1.5, 0.0, 100.0), False)
    rig.frames(4)
    rig.ask(rig.control.set_paused, True)
    assert rig.control.paused() and rig.control.state() == "Paused"
    before = len(rig.of(ev.FrameMeasured))
    rig.frames(4)
    assert rig.pulses_since(before) == 0
    rig.ask(rig.control.set_paused, False)
    rig.frames(6)
    assert rig.control.state() == "Guiding" and rig.pulses_since(before + 4) > 0
    states = [(e.previous, e.state) for e in rig.of(ev.StateChanged)]
    assert ("guiding", "stopped") in states and ("paused", "guiding") in states


def test_a_dither_while_not_guiding_is_refused_and_the_settings_can_change(rig):
    rig.frames(4)
    rig.ask(rig.control.stop)
    with pytest.raises(RemoteError, match="cannot dither while Stopped"):
        rig.ask(rig.control.dither, 5.0, False, Settle())
    rig.ask(rig.control.set_algo_param, "dec", "Proportional", 0.3)
    assert rig.control.algo_params("dec")["Proportional"] == 0.3
    assert rig.guider.controller.axes[1].settings.proportional == (0.7, 0.3)
    rig.ask(rig.control.set_dec_guide_mode, "North")
    assert rig.control.dec_guide_mode() == "North"
    rig.ask(rig.control.set_output_enabled, False)
    rig.ask(rig.control.guide, Settle(1.5, 0.0, 100.0), False)
    before = len(rig.of(ev.FrameMeasured))
    rig.frames(5)
    assert not rig.control.output_enabled() and rig.pulses_since(before) == 0
    assert rig.guider.state in (GuiderState.PULL_IN, GuiderState.GUIDING)
    assert rig.of(ev.SettleDone)[-1].status == 0  # frames not corrected still settle
    assert rig.control.search_region() == round(rig.guider.settings.max_shift)


def test_settling_fails_at_its_timeout_when_the_stars_stay_away(rig):
    rig.frames(8)
    rig.ask(rig.control.guide, Settle(pixels=0.0001, time=5.0, timeout=40.0), False)
    rig.frames(5)
    done = rig.of(ev.SettleDone)[-1]
    assert done.status == 1 and "timed out" in done.error and done.total_frames >= 3


def test_settling_ends_at_its_timeout_even_when_no_frame_comes(rig):
    rig.frames(6)
    rig.ask(rig.control.guide, Settle(pixels=1.0, time=5.0, timeout=30.0), False)
    began = len(rig.of(ev.SettleDone))
    rig.mount.now += 31.0  # the camera stopped: the loop only waits
    rig.guider.serve()
    done = rig.of(ev.SettleDone)[began:]
    assert [d.status for d in done] == [1] and "no frame" in done[0].error
    assert not rig.control.settling()
