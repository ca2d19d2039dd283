"""The rebuild checked against the log: PHD2's own algorithms, replayed on a night they
guided, send what the log says they sent."""

from __future__ import annotations

import numpy as np
import pytest

from donutguide.guide.replay import read_guide_log
from donutguide.guide.replay.backlash import Backlash
from donutguide.guide.replay.guiders import PHD2Guider
from donutguide.guide.replay.phd2_rules import Hysteresis, ResistSwitch, algorithm_of
from donutguide.guide.replay.rebuild import rebuild
from donutguide.guide.replay.run import replay
from tests.guide.replay.nights import NIGHTS, night


@pytest.mark.parametrize("name", [NIGHTS[2], NIGHTS[3]])  # the two guided by Hysteresis
def test_phd2_s_algorithms_replayed_reproduce_the_log_s_guide_distances(name):
    section = read_guide_log(night(name)).sections[0]
    guider = PHD2Guider(
        section, algorithm_of(section.ra_algorithm), algorithm_of(section.dec_algorithm), True
    )
    run = replay("phd2", rebuild(section), guider, lock_moves=True)
    asked = np.array(guider.guide_px)
    # the log's distances have 3 decimals, its pulses whole ms at its rates
    tolerance = 0.0015 + 0.002 * np.array([section.x_rate, section.y_rate])
    same = np.abs(asked - np.stack([section.ra_guide, section.dec_guide], axis=1)) <= tolerance
    assert same.mean(axis=0).min() >= 0.99
    assert np.median(np.abs(run.ra - section.ra_raw)) < 0.002  # the star where it was seen


def test_the_rebuild_with_the_log_s_own_pulses_gives_back_its_raw_distances():
    section = read_guide_log(night(NIGHTS[0])).sections[0]  # dithered 15 times
    open_loop = rebuild(section)
    moved = np.concatenate(([0.0], np.cumsum(section.ra_pulse_px)[:-1]))
    assert np.allclose(open_loop.ra - moved - section.lock_ra, section.ra_raw)
    # the dithers undone: the open loop does not jump where the lock did
    jumps = np.flatnonzero(section.dithered)
    assert jumps.size >= 10
    assert np.max(np.abs(np.diff(open_loop.ra)[jumps - 1])) < 1.5
    assert np.max(np.abs(np.diff(section.ra_raw)[jumps - 1])) > 3.0


def test_hysteresis_follows_phd2_s_rule():
    h = Hysteresis(0.1, 0.7, 0.2)
    assert h.result(0.15) == 0.0  # below the minimum move
    assert h.result(1.0) == pytest.approx(0.7 * 0.9)
    assert h.result(1.0) == pytest.approx(0.7 * (0.9 + 0.1 * 0.63))


def test_resist_switch_waits_for_three_votes_and_switches_fast_on_a_big_one():
    r = ResistSwitch(1.0, 0.2, True)
    assert [r.result(0.3) for _ in range(3)] == [0.0, 0.0, 0.3]
    assert r.result(-0.3) == 0.0  # the other side: vetoed
    assert r.result(-0.7) == -0.7  # beyond three minimum moves: at once


def test_backlash_eats_the_play_after_a_reversal():
    play = Backlash(100.0)
    assert play.move(50.0) == 50.0
    assert play.move(-80.0) == 0.0
    assert play.move(-70.0) == -50.0
    assert play.move(30.0) == 0.0
