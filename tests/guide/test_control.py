"""The controller's parts, each alone."""

from __future__ import annotations

import math

import numpy as np
import pytest

from donutguide.guide.calibration import Calibration
from donutguide.guide.control import AxisControl, ControlSettings
from donutguide.guide.correct import sigmas_in_ms
from donutguide.guide.predictor import Predictor, _harmonic_residuals, _local_lines


def _axis(**settings) -> AxisControl:
    defaults = {"pull_in_frames": 0, "predictive": False, "deadband_ms": 0.0}
    return AxisControl(0, ControlSettings(**{**defaults, **settings}))


def test_proportional_and_integral_terms():
    axis = _axis(proportional=(0.7, 0.5), integral=(0.1, 0.1))
    first = axis.decide(100.0, 0.0, 25.0, 45.0)
    assert math.isclose(first.requested_ms, -(0.7 * 100 + 0.1 * 100))
    second = axis.decide(100.0, 25.0, 50.0, 70.0)
    assert math.isclose(second.requested_ms, -(0.7 * 100 + 0.1 * 200))
    assert first.mode == "pid"


def test_the_clamp_limits_and_says_so():
    axis = _axis(proportional=(1.0, 1.0), integral=(0.0, 0.0), max_pulse_ms=500.0)
    decision = axis.decide(2000.0, 0.0, 25.0, 45.0)
    assert decision.requested_ms == -500.0 and decision.clamped
    assert "clamped from -2000" in decision.note


def test_the_integrator_does_not_wind_up_while_clamped():
    axis = _axis(proportional=(1.0, 1.0), integral=(0.5, 0.5), max_pulse_ms=500.0)
    for k in range(5):
        axis.decide(5000.0, 25.0 * k, 25.0 * k + 25, 25.0 * k + 45)
    assert axis.integral == 0.0


def test_the_deadband_sends_nothing():
    axis = _axis(proportional=(1.0, 1.0), integral=(0.0, 0.0), deadband_ms=20.0)
    decision = axis.decide(15.0, 0.0, 25.0, 45.0)
    assert decision.requested_ms == 0.0 and "deadband" in decision.note


def test_pull_in_corrects_the_whole_error_first():
    axis = AxisControl(0, ControlSettings(pull_in_frames=2))
    assert axis.decide(300.0, 0.0, 25.0, 45.0).mode == "pull-in"
    assert axis.decide(300.0, 25.0, 50.0, 70.0).requested_ms == -300.0


def _trained(**settings) -> AxisControl:
    """An axis that has learned a 300 s periodic error of 100 ms over 12 frames."""
    axis = AxisControl(0, ControlSettings(pull_in_frames=0, pe_period=300.0, **settings))
    for k in range(12):
        t = 25.0 * k
        axis.decide(100.0 * math.sin(2 * math.pi * t / 300.0), t, t + 25, t + 45)
        axis.applied(0.0)
    return axis


def test_an_outlier_is_held_once_and_a_real_jump_then_accepted():
    axis = _trained(outlier_floor_ms=50.0)
    t = 300.0
    jump = axis.decide(2000.0, t, t + 25, t + 45)
    assert jump.mode == "held" and jump.requested_ms == 0.0
    again = axis.decide(2000.0, t + 25, t + 50, t + 70)
    assert again.mode != "held" and again.requested_ms < -500


def test_the_predictor_learns_a_periodic_error_and_its_period():
    predictor = Predictor()
    for k in range(60):
        t = 25.0 * k
        predictor.add(t, 120.0 * math.sin(2 * math.pi * t / 480.0) + 3.0 * t / 60)
    assert predictor.found is not None and abs(predictor.found - 480.0) < 25.0
    t = 60 * 25.0
    expected = 120.0 * math.sin(2 * math.pi * (t + 10) / 480.0) + 3.0 * (t + 10) / 60
    assert abs(predictor.predict(t, t + 20) - expected) < 10.0


def test_reset_forgets_history():
    axis = AxisControl(0, ControlSettings())
    axis.decide(100.0, 0.0, 25.0, 45.0)
    axis.applied(-100.0)
    axis.reset()
    assert axis.integral == 0 and axis.applied_total == 0 and not axis.predictor.times


def test_dec_guiding_can_be_one_direction_or_off():
    def dec(mode: str, error: float) -> float:
        settings = ControlSettings(
            pull_in_frames=0, predictive=False, deadband_ms=0.0, dec_guiding=mode
        )
        return AxisControl(1, settings).decide(error, 0.0, 25.0, 45.0)

    assert dec("both", 100.0).requested_ms < 0 and dec("both", -100.0).requested_ms > 0
    assert dec("north", 100.0).requested_ms == 0.0  # a South pulse: not sent
    assert "Dec guiding north" in dec("north", 100.0).note
    assert dec("north", -100.0).requested_ms > 0
    assert dec("south", 100.0).requested_ms < 0 and dec("south", -100.0).requested_ms == 0
    assert dec("off", 100.0).requested_ms == 0 and dec("off", -100.0).requested_ms == 0
    ra = AxisControl(0, ControlSettings(pull_in_frames=0, predictive=False, dec_guiding="off"))
    assert ra.decide(100.0, 0.0, 25.0, 45.0).requested_ms < 0  # RA is not touched
    with pytest.raises(ValueError, match="dec_guiding must be one of"):
        ControlSettings(dec_guiding="sideways")


@pytest.mark.parametrize("pull_in", [0, 2])
def test_an_error_within_its_measurements_noise_is_not_corrected(pull_in):
    axis = _axis(proportional=(0.7, 0.5), integral=(0.0, 0.0), pull_in_frames=pull_in)
    noisy = axis.decide(30.0, 0.0, 25.0, 45.0, sigma=50.0)
    assert noisy.requested_ms == 0.0 and "within the measurement's noise (±50 ms)" in noisy.note
    clear = axis.decide(80.0, 25.0, 50.0, 70.0, sigma=50.0)
    assert clear.requested_ms < -50.0  # beyond its noise: corrected as ever


def test_no_noise_deadband_corrects_whatever_the_noise():
    axis = _axis(proportional=(1.0, 1.0), integral=(0.0, 0.0), noise_deadband=0.0)
    assert axis.decide(30.0, 0.0, 25.0, 45.0, sigma=500.0).requested_ms == -30.0


def test_the_predictor_is_not_held_for_one_frames_noise():
    axis = _trained(deadband_ms=0.0)
    decision = axis.decide(100.0 * math.sin(2 * math.pi), 300.0, 325.0, 345.0, sigma=1000.0)
    assert decision.mode == "predictive" and decision.requested_ms != 0.0


def test_pixel_uncertainties_become_those_of_the_pulses():
    calibration = Calibration.from_optics(
        plate_scale=1.3, angle=35.0, guide_rates=(7.5, 7.5), declination=40.0
    )
    sigma = (0.3, 0.1)
    rng = np.random.default_rng(0)
    errors = rng.normal(0.0, sigma, (20000, 2))
    drawn = np.std([calibration.to_mount(e) for e in errors], axis=0)
    np.testing.assert_allclose(sigmas_in_ms(calibration, sigma), drawn, rtol=0.03)


def test_the_predictor_weighs_each_frame_by_how_well_it_was_measured():
    """Every third frame faint (sigma 60 ms against 5): told so, the predictor follows the
    bright frames; not told, the faint frames' noise swings its predictions."""
    rng = np.random.default_rng(3)

    def truth(t: float) -> float:
        return 100.0 * math.sin(2 * math.pi * t / 300.0) + 0.02 * t

    told, blind = Predictor(period=300.0), Predictor(period=300.0)
    errors = {"told": [], "blind": []}
    for k in range(120):
        t = 25.0 * k
        sigma = 60.0 if k % 3 == 0 else 5.0
        value = truth(t) + rng.normal(0.0, sigma)
        told.add(t, value, sigma)
        blind.add(t, value)
        if k >= 20:
            expected = np.mean([truth(u) for u in np.linspace(t + 25, t + 45, 5)])
            errors["told"].append(told.predict(t + 25, t + 45) - expected)
            errors["blind"].append(blind.predict(t + 25, t + 45) - expected)
    rms = {name: float(np.sqrt(np.mean(np.square(e)))) for name, e in errors.items()}
    assert rms["told"] < 0.7 * rms["blind"], rms


def test_a_steady_drift_below_the_deadband_is_held_about_the_lock_position():
    """4 ms of drift a frame, a 20 ms deadband: the predicted corrections go out one
    deadband long once the error is half of one, so the error swings about zero (waiting
    for it to reach the deadband left it trailing by 8.9 ms on average)."""
    axis = _axis(predictive=True, deadband_ms=20.0)
    errors = []
    for k in range(200):
        t = 25.0 * k
        error = 4.0 * (k + 0.5) + axis.applied_total  # the drift at mid-exposure, corrected
        decision = axis.decide(error, t + 10.0, t + 25.0, t + 45.0)
        assert decision.requested_ms == 0.0 or abs(decision.requested_ms) >= 20.0
        axis.applied(decision.requested_ms)
        errors.append(error)
    settled = np.array(errors[50:])
    assert np.all(np.abs(settled) <= 20.0)
    assert abs(settled.mean()) < 2.0, settled.mean()


def test_the_local_lines_are_the_straight_lines_through_the_points_before():
    rng = np.random.default_rng(5)
    t = 5000.0 + np.cumsum(rng.uniform(0.5, 30.0, 60))
    v = 0.01 * t + rng.normal(0.0, 50.0, t.size)
    expected = [np.polyval(np.polyfit(t[k - 5 : k], v[k - 5 : k], 1), t[k]) for k in range(5, 60)]
    np.testing.assert_allclose(_local_lines(t, v), expected, rtol=0, atol=1e-8)


def test_a_second_a_frame_the_period_is_still_found():
    """At 1 s a frame the period is searched for every 5 s, not every frame."""
    predictor = Predictor()
    for k in range(1500):
        predictor.add(float(k), 120.0 * math.sin(2 * math.pi * k / 480.0) + 0.05 * k)
    assert predictor.found is not None and abs(predictor.found - 480.0) < 25.0
    assert predictor.searched >= 1499.0 - 5.0


def test_the_period_search_leaves_what_a_fit_for_each_period_would():
    rng = np.random.default_rng(7)
    t = 3000.0 + np.cumsum(rng.uniform(0.5, 40.0, 300))
    v = 80.0 * np.sin(2 * math.pi * t / 333.0) + 0.02 * t + rng.normal(0.0, 30.0, t.size)
    periods = np.geomspace(90.0, 1200.0, 25)
    left, base = _harmonic_residuals(t, v, periods)
    for period, got in zip(periods, left, strict=True):
        design = np.stack(
            [np.ones_like(t), t / 3600.0]
            + [f(2 * math.pi * h * t / period) for h in (1, 2) for f in (np.cos, np.sin)],
            axis=1,
        )
        assert math.isclose(got, np.linalg.lstsq(design, v)[1][0], rel_tol=1e-6)
    assert math.isclose(base, np.linalg.lstsq(design[:, :2], v)[1][0], rel_tol=1e-9)


def test_the_hindcast_predicts_each_frame_from_the_frames_before_it_only():
    predictor = Predictor(period=240.0)
    times = 35.0 * np.arange(14) + 15.0
    moments = times[:, None] + np.linspace(-15.0, 15.0, 5)  # each a 30 s exposure's mean
    values = np.mean(600.0 * np.sin(2 * math.pi * moments / 240.0) + 0.1 * moments, axis=1)
    values[-1] += 50.0  # the last frame off the model: only its own error shows it
    for t, v in zip(times, values, strict=True):
        predictor.add(float(t), float(v))
    errors = predictor.hindcast(3, 30.0)
    before = Predictor(period=240.0)
    for t, v in zip(times[:-1], values[:-1], strict=True):
        before.add(float(t), float(v))
    expected = values[-1] - before.predict(times[-1] - 15.0, times[-1] + 15.0)
    assert errors.size == 3 and math.isclose(errors[-1], expected, rel_tol=1e-9)
    assert abs(errors[-1] - 50.0) < 1.0 and np.all(np.abs(errors[:-1]) < 1.0)


def test_a_periodic_error_sampled_seven_times_a_cycle_is_cancelled_from_its_second_cycle():
    """35 s frames of a 4-minute, +-600 ms periodic error (the NITES night): the smoothers
    cannot follow it; the periodic fit, with its record, takes over within 1.4 cycles."""
    axis, errors = AxisControl(0, ControlSettings()), []
    for k in range(40):
        start = 35.0 * k
        moments = start + np.linspace(0.0, 30.0, 31)
        open_loop = float(np.mean(600.0 * np.sin(2 * math.pi * moments / 240.0) + moments / 6))
        error = open_loop + axis.applied_total
        errors.append(error)
        decision = axis.decide(error, start + 15.0, start + 35.0, start + 65.0)
        axis.applied(decision.requested_ms)
    assert np.sqrt(np.mean(np.square(errors[:10]))) > 250.0  # before: hardly held
    assert np.max(np.abs(errors[12:])) < 30.0, np.round(errors).tolist()
