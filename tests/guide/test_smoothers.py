"""The bank of smoothers: it learns from the night which gain predicts best."""

from __future__ import annotations

import math

import numpy as np

from donutguide.guide.control import AxisControl
from donutguide.guide.smoothers import _GAINS, SmootherBank
from donutguide.settings import ControlSettings


def _one_step_errors(values) -> np.ndarray:
    bank, errors = SmootherBank(), []
    for k, value in enumerate(values):
        if k > 50:
            errors.append(value - bank.predict(1.0))
        bank.add(float(value))
    return np.array(errors)


def test_on_pure_seeing_it_does_not_chase_the_noise():
    noise = np.random.default_rng(1).normal(0.0, 1.0, 3000)
    rms = math.sqrt(np.mean(_one_step_errors(noise) ** 2))
    assert rms < 1.1  # chasing each frame (gain 1) would leave sqrt(2) = 1.41


def test_a_drift_with_curvature_is_followed_without_lag():
    k = np.arange(600, dtype=float)
    drift = 0.5 * k + 0.002 * k**2
    assert np.max(np.abs(_one_step_errors(drift))) < 1e-6


def test_a_slow_wander_under_seeing_is_predicted_as_well_as_the_kalman_filter_would():
    q, r = 0.3**2, 0.5**2  # the wander's step and the seeing, variances
    rng = np.random.default_rng(2)
    wander = np.cumsum(rng.normal(0.0, 0.3, 4000)) + rng.normal(0.0, 0.5, 4000)
    mine = math.sqrt(np.mean(_one_step_errors(wander) ** 2))
    ahead = (q + math.sqrt(q * q + 4 * q * r)) / 2  # the filter's steady prediction variance
    best = math.sqrt(ahead + r)  # 0.672: no predictor knowing only the past does better
    hold = math.sqrt(np.mean(np.diff(wander)[50:] ** 2))
    assert mine < 1.03 * best and mine < 0.9 * hold, (mine, best, hold)


def test_the_weights_sum_to_one_and_a_reset_forgets():
    bank = SmootherBank()
    for v in range(30):
        bank.add(float(v))
    assert math.isclose(bank.weights().sum(), 1.0)
    bank.reset()
    assert bank.frames == 0 and not bank.ready() and not bank.recent


def test_with_dec_backlash_a_small_reversal_waits_and_a_reversing_pulse_takes_up_the_play():
    settings = ControlSettings(pull_in_frames=0, deadband_ms=0.0, dec_backlash_ms=300.0)
    axis = AxisControl(1, settings)
    rng = np.random.default_rng(3)
    for k in range(40):  # a northward drift with a little seeing, corrected
        error = 20.0 * k + rng.normal(0.0, 5.0) + axis.applied_total
        decision = axis.decide(error, 2.0 * k, 2.0 * k + 2, 2.0 * k + 3)
        axis.applied(decision.requested_ms)
    assert axis.side == -1
    t = 80.0
    small = axis.decide(axis.applied_total + 800.0 - 50.0, t, t + 2, t + 3)  # 50 ms back
    assert small.requested_ms == 0.0 and "reverse" in small.note
    again = axis.decide(axis.applied_total + 800.0 - 100.0, t + 2, t + 4, t + 5)
    assert again.requested_ms > 300.0  # the reversal, with the play added


def _fast_periodic_bank() -> SmootherBank:
    """A bank fed a periodic error sampled 7 times a cycle under seeing: it cannot follow."""
    bank, seeing = SmootherBank(), np.random.default_rng(4).normal(0.0, 100.0, 20)
    for k in range(20):
        bank.add(600.0 * math.sin(2 * math.pi * k / 7.0) + seeing[k])
    return bank


def test_a_newcomer_with_a_good_record_weighs_at_once_and_one_with_a_bad_record_not():
    truth = 600.0 * math.sin(2 * math.pi * 20 / 7.0)
    good = _fast_periodic_bank()
    good.offer(truth, record=[3.0, -4.0])
    assert abs(good.predict(1.0) - truth) < 1.0
    bad = _fast_periodic_bank()
    own = bad.predict(1.0)
    bad.offer(truth, record=[900.0, -800.0])
    assert abs(bad.predict(1.0) - own) < 1.0 and abs(own - truth) > 100.0


def test_a_newcomers_score_is_the_mean_of_its_squared_errors_the_newest_counting_most():
    bank = _fast_periodic_bank()
    bank.offer(0.0, record=[3.0, 4.0])
    assert math.isclose(bank.other_score, (0.99 * 9.0 + 16.0) / 1.99)
    bank.add(0.0)  # its prediction, 0, was right: the score falls
    assert math.isclose(bank.other_score, (0.99**2 * 9.0 + 0.99 * 16.0) / (1 + 0.99 + 0.99**2))


def test_the_smoothers_scores_are_means_the_first_frame_not_weighing_more():
    bank = SmootherBank()
    for v in (0.0, 10.0, 10.0, 30.0):
        bank.add(v)
    # the gain-1 level smoother (no trend) predicts the last value: it missed by 10, 0, 20
    mean = (0.99**2 * 100.0 + 0.99 * 0.0 + 400.0) / (0.99**2 + 0.99 + 1.0)
    assert math.isclose(bank.score[_GAINS.size - 1], mean)
