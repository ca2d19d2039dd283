"""One gate before the mount: finite pulses within the mount's maximum, on the axes
allowed, each logged with its source; requests outside sane ranges refused."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from donutguide.errors import InputError
from donutguide.guide import events as ev
from donutguide.guide.dither import LockOffset
from donutguide.guide.gate import Gate, GateLimits, Refused
from donutguide.guide.settle import Settle
from donutguide.mounts import MountModel, SimulatedMount
from donutguide.mounts.base import Direction, MountBase, Pulse
from donutguide.settings import ControlSettings
from tests.guide.test_remote import Rig


class _Recording(MountBase):
    """A mount that keeps every pulse it is sent."""

    def __init__(self):
        self.sent: list[tuple[Direction, float]] = []

    def pulse_guide(self, direction: Direction, duration_ms: float) -> Pulse:
        self.sent.append((direction, duration_ms))
        return Pulse(direction, duration_ms, duration_ms)


@pytest.fixture
def rig(tmp_path):
    return Rig(tmp_path)


def _dec_sent(rig: Rig) -> int:
    return len(rig.mount._pulses["dec"])


def _mount_axes(rig: Rig, offset: LockOffset) -> np.ndarray:
    """The lock offset along the mount's RA and Dec axes (px)."""
    matrix = rig.guider.calibration.matrix
    return np.linalg.solve(matrix / np.linalg.norm(matrix, axis=0), [offset.dx, offset.dy])


def test_a_long_move_is_split_into_pulses_no_longer_than_the_maximum():
    mount = _Recording()
    gate = Gate(mount, lambda: GateLimits(max_pulse_ms=3000.0))
    corrections = gate.move((7000.0, -1000.0), source="calibration")
    ra = [ms for d, ms in mount.sent if d.axis == "ra"]
    assert max(ms for _, ms in mount.sent) <= 3000.0
    assert sum(ra) == pytest.approx(7000.0) and len(ra) == 3
    assert [ms for d, ms in mount.sent if d is Direction.SOUTH] == [1000.0]
    assert {c.source for c in corrections} == {"calibration"}


def test_a_move_too_long_to_split_and_a_pulse_that_is_not_finite_are_refused():
    mount = _Recording()
    gate = Gate(mount, lambda: GateLimits(max_pulse_ms=3000.0, max_pieces=4))
    with pytest.raises(Refused, match="3000 ms"):
        gate.move((14911544.0, 0.0), source="dither")
    for value in (math.nan, math.inf, -math.inf):
        with pytest.raises(Refused, match="finite"):
            gate.pulse("ra", value, source="guide")
    with pytest.raises(Refused, match="3000 ms"):
        gate.pulse("dec", 3500.0, source="guide")  # one pulse is never split nor clipped
    assert mount.sent == []


def test_with_guide_output_disabled_a_move_sends_nothing_and_says_so():
    mount, told = _Recording(), []
    gate = Gate(mount, lambda: GateLimits(enabled=False), lambda *given: told.append(given))
    corrections = gate.move((400.0, -300.0), source="dither")
    assert mount.sent == [] and [source for source, _ in told] == ["dither"]
    assert all(c.sent_ms == 0 and "guide output disabled" in c.note for c in corrections)


def test_the_dec_guide_mode_is_obeyed_at_the_gate():
    mount = _Recording()
    gate = Gate(mount, lambda: GateLimits(max_pulse_ms=3000.0, dec_guiding="north"))
    with pytest.raises(Refused, match="Dec guiding north"):
        gate.pulse("dec", -200.0, source="guide")
    gate.pulse("dec", 200.0, source="guide")
    assert mount.sent == [(Direction.NORTH, 200.0)]


def test_huge_dithers_are_refused_naming_the_limit_and_nothing_moves(rig):
    rig.frames(10)
    before = (len(rig.mount._pulses["ra"]), _dec_sent(rig), rig.guider.lock_offset)
    for amount in (1e6, 1e308, 20.5):
        with pytest.raises(InputError, match=r"max_dither = 20 px"):
            rig.control._dither(amount, False, Settle())
    assert (len(rig.mount._pulses["ra"]), _dec_sent(rig), rig.guider.lock_offset) == before
    rig.frames(3)
    assert rig.control.state() == "Guiding"


def test_an_ra_only_dither_after_a_normal_one_keeps_the_dec_offset_and_sends_no_dec(rig):
    rig.frames(10)
    rig.control._dither(5.0, False, Settle(1.5, 0.0, 100.0))
    rig.frames(4)
    dec_before = _mount_axes(rig, rig.guider.lock_offset)[1]
    assert abs(dec_before) > 0.05  # the first dither moved Dec
    sent, logged = _dec_sent(rig), len(rig.guider.store.rows("corrections"))
    rig.control._dither(5.0, True, Settle(1.5, 0.0, 100.0))
    assert _dec_sent(rig) == sent  # the mount was sent no Dec pulse
    assert _mount_axes(rig, rig.guider.lock_offset)[1] == pytest.approx(dec_before, abs=1e-9)
    rows = rig.guider.store.rows("corrections")
    dither = [r for r in rows[logged:] if r["source"] == "dither"]
    assert dither and all(r["axis"] == "ra" and r["sent_ms"] > 0 for r in dither)
    assert all(r["frame"] == 0 and r["run"] == rig.guider.store.run for r in dither)
    assert {r["source"] for r in rows} >= {"guide", "dither"}


def test_with_dec_guiding_off_a_dither_moves_ra_only(tmp_path):
    rig = Rig(tmp_path, replace(ControlSettings(), dec_guiding="off"))
    rig.frames(10)
    sent = _dec_sent(rig)
    rig.control._dither(5.0, False, Settle(1.5, 0.0, 100.0))
    assert _dec_sent(rig) == sent
    assert _mount_axes(rig, rig.guider.lock_offset)[1] == pytest.approx(0.0, abs=1e-9)


def test_lock_positions_outside_the_frame_or_beyond_max_shift_are_refused(rig):
    rig.frames(6)
    before = rig.guider.lock_offset
    for x, y, limit in (
        (1e308, 10.0, "outside the frame"),
        (-1.0, 10.0, "outside the frame"),
        (math.nan, 10.0, "finite"),
        (127.5 + 117.0, 127.5, "max_shift"),  # inside the 256 px frame, 117 px away
    ):
        with pytest.raises(InputError, match=limit):
            rig.ask(rig.control.set_lock_position, x, y, True)
    assert rig.guider.lock_offset == before
    rig.ask(rig.control.set_lock_position, 127.5 + 3.0, 127.5 - 2.0, True)
    assert rig.guider.lock_offset == LockOffset(3.0, -2.0)


def test_a_lock_offset_that_is_not_finite_never_reaches_the_mount(rig):
    rig.frames(6)
    rig.guider.lock_offset = LockOffset(math.nan, 0.0)  # however it got there
    steps = [rig.guider.step(*_exposed(rig)) for _ in range(2)]
    assert all(not s.pulses for s in steps)
    assert all(math.isfinite(p.duration) for axis in rig.mount._pulses.values() for p in axis)
    assert "not a finite" in steps[0].message


def _exposed(rig: Rig):
    frame, truth = rig.camera.expose()
    return frame, truth["start"], rig.camera.exposure


def test_settings_keep_the_largest_dither_and_it_is_in_the_config_file():
    from donutguide.config.schema import schema

    assert ControlSettings().max_dither == 20.0
    keys = schema()["control"]
    assert "max_dither" in keys and "px" in keys["max_dither"].what


def test_a_simulated_mount_waited_for_finishes_its_pulses():
    mount = SimulatedMount(MountModel())
    mount.pulse_guide(Direction.WEST, 1500.0)
    assert mount.wait_pulses(5.0) and not mount.is_pulse_guiding()


def test_the_dec_guide_mode_is_lifted_for_a_dither_only_as_phd2_does():
    north = GateLimits(dec_guiding="north")
    assert north.allows("dec", -200.0, "dither") and not north.allows("dec", -200.0, "guide")
    assert not GateLimits(dec_guiding="off").allows("dec", 200.0, "dither")
    mount = _Recording()
    corrections = Gate(mount, lambda: north).move((0.0, -400.0), source="dither")
    assert mount.sent == [(Direction.SOUTH, 400.0)]
    assert "Dec guiding north lifted for a dither" in corrections[0].note


@pytest.mark.parametrize("mode", ["north", "south"])
def test_under_a_one_way_dec_guide_mode_dithers_move_dec_both_ways_and_guiding_does_not(
    tmp_path, mode
):
    rig = Rig(tmp_path, replace(ControlSettings(), dec_guiding=mode))
    rig.frames(10)
    for _ in range(4):
        rig.control._dither(5.0, False, Settle(1.5, 0.0, 100.0))
        rig.frames(3)
    rows = rig.guider.store.rows("corrections")
    dec = [r for r in rows if r["axis"] == "dec" and r["sent_ms"]]
    dithered = {r["direction"] for r in dec if r["source"] == "dither"}
    assert dithered == {"N", "S"}  # the lock moved in Dec both ways, as PHD2's dithers do
    assert all("lifted for a dither" in r["note"] for r in dec if r["source"] == "dither"
               and r["direction"] != mode[0].upper())  # fmt: skip
    guided = {r["direction"] for r in dec if r["source"] == "guide"}
    assert guided <= {mode[0].upper()}  # the control stays one way
    assert any(abs(d.dy) > 0.05 for d in rig.of(ev.Dithered))
