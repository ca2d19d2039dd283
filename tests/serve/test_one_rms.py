"""One RMS for one run: the console's summary, the monitor (RA/Dec and x/y) and its replay
of the log give PHD2's figure over the same frames, a dither's jump left out."""

from __future__ import annotations

import pytest

from donutguide.guide import events as ev
from donutguide.guide.settle import Settle
from donutguide.serve.monitor import MonitorState
from donutguide.serve.monitor.replay import replay
from tests.guide.test_remote import Rig


def test_the_summary_the_monitor_both_ways_and_the_replay_give_one_rms(tmp_path):
    rig = Rig(tmp_path)
    seen = rig.guider.events.queue(100_000)  # as the live monitor hears the guider
    rig.frames(12)
    rig.ask(rig.control.dither, 5.0, False, Settle(pixels=1.0, time=20.0, timeout=200.0))
    rig.frames(12)
    live = MonitorState()
    while (event := seen.get(timeout=0)) is not None:
        live.apply(event)
    shown = live.status()["rms"]["all"]
    summary = rig.guider.store.summary()
    replayed = replay(tmp_path / "guide.sqlite").status()["rms"]["all"]
    assert shown["count"] == replayed["count"] == summary["guided"] > 10
    assert shown["total"] == pytest.approx(summary["rms_px"], rel=1e-9)
    assert replayed["total"] == pytest.approx(summary["rms_px"], rel=1e-9)
    assert (shown["ra"], shown["dec"]) == pytest.approx(
        (summary["rms_ra_px"], summary["rms_dec_px"]), rel=1e-9
    )
    assert replayed["total_xy"] == pytest.approx(shown["total_xy"], rel=1e-9)
    # x/y from the lock in effect: the same motion as RA/Dec, turned; not the dither's jump
    assert shown["total_xy"] == pytest.approx(shown["total"], rel=0.05)
    assert shown["total"] < 0.5  # px: guided, where the 5 px dither would give over 1
    measured = rig.of(ev.FrameMeasured) + rig.of(ev.FrameRefused)
    assert summary["frames"] == len(measured) and summary["unmeasured"] == 0
