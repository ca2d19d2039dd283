"""The guider's states change in one transition table; pause is a flag beside the state;
a stopped or paused guider never starts guiding unasked; losing the stars is said."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from donutguide.frames import Frame
from donutguide.guide import events as ev
from donutguide.guide.settle import Settle
from donutguide.guide.states import TRANSITIONS, Cause, GuiderState, IllegalTransition, next_state
from donutguide.settings import ControlSettings
from donutguide.sources import SimulatedCamera
from tests.guide.test_remote import Rig


@pytest.fixture
def rig(tmp_path):
    return Rig(tmp_path)


def _faint(rig: Rig) -> Frame:
    """A frame of pure noise under another key (another size): too faint for a reference."""
    noise = np.random.default_rng(5).normal(1000.0, 10.0, (64, 64))
    frame, _ = rig.camera.expose()
    return Frame(noise, frame.header, "faint.fits")


def _sent(rig: Rig, since: int) -> int:
    return rig.pulses_since(since)


def test_the_table_rejects_an_illegal_transition():
    with pytest.raises(IllegalTransition, match="stopped"):
        next_state(GuiderState.STOPPED, Cause.PULLED_IN)
    assert next_state(GuiderState.PULL_IN, Cause.PULLED_IN) is GuiderState.GUIDING
    # only a request to guide leads out of stopped or looping into a correcting state
    for state in (GuiderState.STOPPED, GuiderState.LOOPING):
        for (source, cause), target in TRANSITIONS.items():
            if source is state and target.corrects:
                assert cause in (Cause.GUIDE, Cause.GUIDE_BEFORE_REFERENCE), (source, cause)


def test_a_stopped_guider_never_starts_guiding_unasked(rig):
    rig.frames(8)
    rig.ask(rig.control.stop)
    rig.guider.step(_faint(rig), rig.mount.now, 10.0)  # a faint first frame of a new key
    assert rig.guider.state is GuiderState.STOPPED
    before = len(rig.of(ev.FrameMeasured))
    rig.frames(5)  # back to the first key: its reference again, from the library
    assert rig.guider.state is GuiderState.STOPPED and _sent(rig, before) == 0


def test_a_paused_guider_never_starts_guiding_unasked(rig):
    rig.frames(8)
    rig.ask(rig.control.set_paused, True)
    rig.guider.step(_faint(rig), rig.mount.now, 10.0)
    assert rig.guider.paused and rig.control.state() == "Paused"
    before = len(rig.of(ev.FrameMeasured))
    rig.frames(5)
    assert rig.guider.paused and _sent(rig, before) == 0
    assert rig.control.state() == "Paused"


def test_guide_while_paused_answers_settles_and_stays_paused_as_phd2(rig):
    rig.frames(8)
    rig.ask(rig.control.set_paused, True)
    before = len(rig.of(ev.FrameMeasured))
    rig.ask(rig.control.guide, Settle(1.5, 0.0, 30.0), False)
    assert rig.control.state() == "Paused" and rig.control.paused()
    assert rig.of(ev.SettleBegin)
    rig.frames(4)
    assert _sent(rig, before) == 0
    rig.ask(rig.control.set_paused, False)
    rig.frames(4)
    assert rig.control.state() == "Guiding" and _sent(rig, before) > 0


def test_clear_calibration_answers_from_another_thread(rig):
    rig.frames(3)
    rig.ask(rig.control.clear_calibration)
    messages = [row["message"] for row in rig.guider.store.rows("events")]
    assert any("clear calibration" in m for m in messages)


def test_the_hold_reason_names_what_holds_the_pulses(rig):
    rig.frames(8)
    assert rig.guider.hold_reason(rig.mount.now) == ""
    rig.ask(rig.control.set_output_enabled, False)
    assert rig.guider.hold_reason(rig.mount.now) == "guide output disabled"
    rig.ask(rig.control.set_output_enabled, True)
    rig.ask(rig.control.set_paused, True)
    assert rig.guider.hold_reason(rig.mount.now) == "paused"
    rig.ask(rig.control.set_paused, False)
    rig.ask(rig.control.loop)
    assert rig.guider.hold_reason(rig.mount.now).startswith("looping")


def _lose_the_stars(rig: Rig) -> list:
    rig.frames(6)
    other = SimulatedCamera(rig.mount, angle=20.0, exposure=10.0, readout=2.0, substeps=2, seed=9)
    steps = []
    for _ in range(6):
        frame, truth = other.expose()
        steps.append(rig.guider.step(frame, truth["start"], other.exposure))
    return steps


def test_stars_lost_while_guiding_wait_by_the_policy_and_say_so(tmp_path):
    rig = Rig(tmp_path, replace(ControlSettings(), star_lost="wait"))
    steps = _lose_the_stars(rig)
    assert not rig.of(ev.ReferenceChanged)[1:]  # no new reference taken
    assert all(not s.pulses for s in steps)
    lost = rig.of(ev.StarLost)
    assert len(lost) == 1 and "wait" in lost[0].message
    assert any(a.level == "warning" and "lost" in a.message for a in rig.of(ev.Alert))


def test_stars_lost_while_guiding_are_reacquired_with_a_warning(rig):
    _lose_the_stars(rig)
    assert len(rig.of(ev.ReferenceChanged)) == 2
    assert len(rig.of(ev.StarLost)) == 1
    assert any(a.level == "warning" and "lost" in a.message for a in rig.of(ev.Alert))
