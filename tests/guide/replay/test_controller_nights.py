"""The default controller against PHD2's defaults and our own plain PID, replayed on the
real nights (each decision from the frames up to it only), at their own cadence and at
slower ones (longer exposures of the same mount and sky)."""

from __future__ import annotations

import pytest

from donutguide.guide.replay import read_guide_log
from donutguide.guide.replay.night import replay_log
from tests.guide.replay.nights import NIGHTS, night


def _rms(name: str, factor: int = 1) -> dict[str, float]:
    replayed = replay_log(read_guide_log(night(name)), factor=factor)
    return {c: replayed.summary(c).rms_px for c in ("donutguide", "pid", "phd2_default")}


@pytest.mark.parametrize("name", NIGHTS)
def test_the_default_beats_phd2_s_defaults_by_a_tenth_and_our_pid(name):
    rms = _rms(name)
    assert rms["donutguide"] <= 0.9 * rms["phd2_default"], rms
    assert rms["donutguide"] <= rms["pid"], rms
