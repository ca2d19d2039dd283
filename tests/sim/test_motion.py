"""The simulator's real-night effects: seeing's tip-tilt, gusts, a wandering worm, Dec gear."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from donutguide.mounts.base import Direction
from donutguide.mounts.simulated import MountModel, SimulatedMount
from donutguide.sim.gear import Gear
from donutguide.sim.gusts import Gusts
from donutguide.sim.periodic import PeriodicError
from donutguide.sim.seeing import Atmosphere, tilt_rms


def test_tilt_is_a_few_tenths_of_an_arcsec_at_one_to_two_seconds_and_averages_down():
    for aperture in (0.1, 0.2, 0.3):
        for exposure in (1.0, 2.0):
            assert 0.2 <= tilt_rms(2.0, aperture, exposure) <= 0.5
    rms = [tilt_rms(2.0, 0.2, t) for t in (1, 2, 5, 25, 60)]
    assert all(a > b for a, b in itertools.pairwise(rms))
    assert rms[-1] < 0.4 * rms[0]
    assert tilt_rms(3.0, 0.2, 2.0) > tilt_rms(1.5, 0.2, 2.0)


@pytest.mark.parametrize("exposure", [1.0, 5.0, 30.0])
def test_drawn_motion_has_the_rms_the_model_states(exposure):
    atmosphere = Atmosphere(seeing=2.0, aperture=0.2, seed=4)
    starts = np.arange(0.0, 4 * 3600.0, 1.25 * exposure)
    means = np.array([atmosphere.mean(s, s + exposure) for s in starts])
    drawn = means.std(axis=0)
    assert np.allclose(drawn, atmosphere.rms(exposure), rtol=0.1)
    again = Atmosphere(seeing=2.0, aperture=0.2, seed=4).mean(starts[7], starts[7] + exposure)
    assert again == pytest.approx(tuple(means[7]))


def test_bad_atmosphere_is_refused():
    with pytest.raises(ValueError, match="positive"):
        Atmosphere(seeing=0.0)
    with pytest.raises(ValueError, match="as many"):
        Atmosphere(taus=(1.0,), weights=(0.5, 0.5))


def test_gusts_come_and_go_along_the_wind():
    gusts = Gusts(per_hour=30.0, size=1.0, direction=0.0, spread=5.0, hours=2.0, seed=2)
    t = np.arange(0.0, 7200.0, 0.5)
    ra, dec = gusts.at(t)
    assert 0.02 < np.mean(ra != 0.0) < 0.07  # ~30 gusts of ~5 s an hour: 4 % of the time
    assert np.abs(ra).max() > 5 * np.abs(dec).max()
    assert np.all(ra >= 0.0)
    start = t[np.argmax(ra)] - 20.0
    assert gusts.mean(start, start + 40.0)[0] > 0.0


def test_periodic_error_has_its_harmonics_and_its_phase_wanders():
    fixed = PeriodicError(amplitude=2.0, period=600.0)
    t = np.arange(0.0, 6000.0, 2.0)
    error = fixed.at(t)
    spectrum = np.abs(np.fft.rfft(error)) / t.size * 2
    frequencies = np.fft.rfftfreq(t.size, 2.0)
    for number, fraction in ((1, 1.0), (2, 0.3), (3, 0.12)):
        k = np.argmin(np.abs(frequencies - number / 600.0))
        assert spectrum[k] == pytest.approx(2.0 * fraction, rel=0.02)
    wandering = PeriodicError(amplitude=2.0, period=600.0, phase_walk=1.0, seed=3)
    late = np.arange(5 * 3600.0, 6 * 3600.0, 2.0)
    assert np.abs(wandering.phase_at(late) - fixed.phase_at(late)).mean() > 0.2
    hours = np.arange(0.0, 47 * 3600.0, 3600.0)
    change = np.diff(wandering.phase_at(hours) - fixed.phase_at(hours))
    assert np.sqrt(np.mean(change**2)) == pytest.approx(1.0, rel=0.3)  # 1 rad RMS an hour


def _dec_moved(mount: SimulatedMount, pulses: list[tuple[Direction, float]]) -> list[float]:
    """Dec error (arcsec) after each pulse, the mount left 5 s to finish it."""
    out = []
    for direction, ms in pulses:
        mount.pulse_guide(direction, ms)
        mount.now += 5.0
        out.append(float(mount.error(mount.now)[1]))
    return out


def test_gear_play_is_taken_up_after_a_reversal_and_only_then():
    model = MountModel(gear=Gear(play_ms=1200.0), guide_rate=0.5, declination=0.0)
    mount = SimulatedMount(model)
    rate = 0.5 * 15.041 / 1000.0  # arcsec per ms
    moved = _dec_moved(mount, [(Direction.NORTH, 1000.0)] * 2 + [(Direction.SOUTH, 500.0)] * 4)
    steps = np.diff([0.0, *moved]) / rate
    assert steps[:2] == pytest.approx([1000.0, 1000.0], abs=2.0)
    assert steps[2:] == pytest.approx([0.0, 0.0, -300.0, -500.0], abs=2.0)


def test_a_half_crossed_gap_stays_half_crossed_and_stiction_eats_short_pulses():
    model = MountModel(gear=Gear(play_ms=1000.0, stiction_ms=50.0), guide_rate=0.5)
    mount = SimulatedMount(model)
    rate = 0.5 * 15.041 / 1000.0
    moved = _dec_moved(
        mount,
        [
            (Direction.SOUTH, 450.0),
            (Direction.NORTH, 40.0),
            (Direction.NORTH, 450.0),
            (Direction.SOUTH, 1200.0),
        ],
    )
    steps = np.diff([0.0, *moved]) / rate
    # south: 50 lost to stiction, 400 into the 1000 ms gap; the 40 ms pulse moves nothing;
    # north: 50 lost, 400 back to where it started (engaged north): nothing moves; south:
    # 50 lost, the whole 1000 ms gap crossed, 150 ms moved
    assert steps == pytest.approx([0.0, 0.0, 0.0, -150.0], abs=2.0)
