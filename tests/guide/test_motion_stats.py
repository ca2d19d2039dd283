"""Measures of open-loop motion against series of known content."""

from __future__ import annotations

import math

import numpy as np
import pytest

from donutguide.guide.motion_stats import band_rms, high_pass_rms, noise_floor


def test_band_rms_keeps_what_is_in_its_band_and_drops_the_rest():
    t = np.arange(0.0, 7200.0, 2.0)
    slow = 3.0 * np.sin(2 * math.pi * t / 600.0)
    fast = 0.5 * np.sin(2 * math.pi * t / 30.0)
    series = slow + fast + 0.01 * t  # the drift is removed first
    assert band_rms(t, series, 300.0, 1200.0) == pytest.approx(3.0 / math.sqrt(2), rel=0.02)
    assert band_rms(t, series, 10.0, 60.0) == pytest.approx(0.5 / math.sqrt(2), rel=0.02)
    assert band_rms(t, series, 60.0, 300.0) < 0.05


def test_noise_floor_and_high_pass_rms_see_white_noise_and_not_drift():
    rng = np.random.default_rng(2)
    noise = rng.normal(0.0, 0.3, 5000)
    drifting = noise + 0.002 * np.arange(5000)
    assert noise_floor(drifting) == pytest.approx(0.3, rel=0.05)
    # PHD2's one-pole high-pass at 2 s frames keeps sqrt(2 a^2 / (1 + a)) of white noise
    alpha = 1.0 / 3.0
    kept = math.sqrt(2 * alpha**2 / (1 + alpha))
    assert high_pass_rms(drifting, 2.0) == pytest.approx(0.3 * kept, rel=0.05)
