"""AlpacaMount against a real ``alpaca-simulators`` server, read back through alpyca."""

from __future__ import annotations

import math

import pytest
from alpaca.telescope import PierSide, Telescope

from donutguide.errors import DonutguideWarning
from donutguide.mounts.alpaca import AlpacaMount
from donutguide.mounts.base import SIDEREAL_ARCSEC_PER_S, Direction, MountError
from tests.alpaca_server import running_alpaca, write_config

pytestmark = pytest.mark.alpaca

WAIT_S = 10.0


@pytest.fixture(scope="module")
def server():
    with running_alpaca() as running:
        yield running


@pytest.fixture(scope="module")
def direct(server):
    """An independent alpyca client, to check what the mount really did."""
    return Telescope(server.address, 0)


@pytest.fixture(scope="module")
def mount(server, direct):
    with pytest.warns(DonutguideWarning, match="parked"):
        mount = AlpacaMount(server.address, 0, timeout=5.0).connect()
    mount.unpark()
    mount.track()
    direct.SyncToCoordinates(6.0, 30.0)  # away from the pole, where Dec would clamp at +90
    yield mount
    mount.close()


def _ra_step_arcsec(before: float, after: float) -> float:
    """Change of RA in arcsec of RA (not on the sky), wrapped to ±180°."""
    return ((after - before + 180.0) % 360.0 - 180.0) * 3600.0


def test_connect_leaves_the_mount_where_it_is_unpark_and_track_prepare_it(mount, direct):
    direct.Park()
    assert direct.AtPark and not direct.Tracking
    with pytest.warns(DonutguideWarning, match="pulses will be refused"):
        mount.connect()
    assert direct.AtPark
    mount.unpark()
    mount.track()
    assert direct.Connected
    assert direct.CanPulseGuide
    assert not direct.AtPark
    assert direct.Tracking


def test_guide_rates_are_the_drivers_in_sidereal_units(mount, direct):
    ra, dec = mount.guide_rates()
    per_sidereal = SIDEREAL_ARCSEC_PER_S / 3600.0
    assert ra == pytest.approx(direct.GuideRateRightAscension / per_sidereal)
    assert dec == pytest.approx(direct.GuideRateDeclination / per_sidereal)
    assert 0.0 < ra < 2.0 and 0.0 < dec < 2.0


def test_pointing_and_declination_are_the_drivers(mount, direct):
    ra, dec = mount.pointing()
    assert ra == pytest.approx(direct.RightAscension * 15.0, abs=1e-6)
    assert dec == pytest.approx(direct.Declination, abs=1e-6)
    assert mount.declination() == pytest.approx(dec, abs=1e-6)


def test_north_pulse_moves_dec_by_rate_times_time_and_south_brings_it_back(mount, direct):
    _, rate_dec = mount.guide_rates()
    expected = rate_dec * SIDEREAL_ARCSEC_PER_S * 1.0  # arcsec for 1000 ms
    start = direct.Declination
    pulse = mount.pulse_guide(Direction.NORTH, 1000)
    assert (pulse.applied_ms, pulse.note) == (1000.0, "")
    assert mount.wait_pulses(WAIT_S)
    north = (direct.Declination - start) * 3600.0
    assert north == pytest.approx(expected, rel=0.1)
    assert mount.pulse_guide(Direction.SOUTH, 1000).applied_ms == 1000.0
    assert mount.wait_pulses(WAIT_S)
    assert abs(direct.Declination - start) * 3600.0 < 0.1 * expected


@pytest.mark.parametrize(("direction", "sign"), [(Direction.WEST, -1), (Direction.EAST, +1)])
def test_west_decreases_ra_and_east_increases_it(mount, direct, direction, sign):
    # ASCOM GuideDirections: guideWest is "West (- right ascension)", guideEast "+".
    rate_ra, _ = mount.guide_rates()
    expected = rate_ra * SIDEREAL_ARCSEC_PER_S * 1.0  # arcsec of RA for 1000 ms
    before = mount.pointing()[0]
    assert mount.pulse_guide(direction, 1000).applied_ms == 1000.0
    assert mount.wait_pulses(WAIT_S)
    step = _ra_step_arcsec(before, mount.pointing()[0])
    assert math.copysign(1.0, step) == sign
    assert abs(step) == pytest.approx(expected, rel=0.1)


def test_is_pulse_guiding_while_a_pulse_runs_and_wait_pulses_sees_it_end(mount):
    assert mount.wait_pulses(WAIT_S)
    mount.pulse_guide(Direction.NORTH, 3000)
    assert mount.is_pulse_guiding()
    assert not mount.wait_pulses(0.1)
    assert mount.wait_pulses(WAIT_S)
    assert not mount.is_pulse_guiding()
    mount.pulse_guide(Direction.SOUTH, 3000)
    assert mount.wait_pulses(WAIT_S)


def test_a_second_pulse_waits_for_the_first_to_end(mount, direct, monkeypatch):
    running_when_sent = []
    send = mount._telescope.PulseGuide

    def spy(direction, duration):
        running_when_sent.append(direct.IsPulseGuiding)
        send(direction, duration)

    monkeypatch.setattr(mount._telescope, "PulseGuide", spy)
    ra0, dec0 = mount.pointing()
    north = mount.pulse_guide(Direction.NORTH, 800)
    west = mount.pulse_guide(Direction.WEST, 800)
    assert mount.wait_pulses(WAIT_S)
    assert running_when_sent == [False, False]
    assert (north.applied_ms, west.applied_ms) == (800.0, 800.0)
    ra1, dec1 = mount.pointing()
    assert dec1 > dec0 and _ra_step_arcsec(ra0, ra1) < 0
    mount.pulse_guide(Direction.SOUTH, 800)
    mount.pulse_guide(Direction.EAST, 800)
    assert mount.wait_pulses(WAIT_S)


def test_duration_is_rounded_to_whole_milliseconds(mount):
    pulse = mount.pulse_guide(Direction.NORTH, 99.6)
    assert (pulse.requested_ms, pulse.applied_ms) == (99.6, 100.0)
    assert mount.wait_pulses(WAIT_S)
    tiny = mount.pulse_guide(Direction.SOUTH, 0.4)
    assert tiny.applied_ms == 0.0 and "1 ms" in tiny.note
    mount.pulse_guide(Direction.SOUTH, 100)
    assert mount.wait_pulses(WAIT_S)


@pytest.mark.parametrize("duration", [0, -5.0, math.nan, math.inf])
def test_invalid_duration_is_a_mount_error(mount, duration):
    with pytest.raises(MountError, match=repr(duration).replace("-", r"\-")):
        mount.pulse_guide(Direction.NORTH, duration)


def test_a_pulse_refused_by_the_mount_is_applied_zero_with_a_note(mount, direct):
    direct.Park()  # the simulator refuses pulses while parked
    try:
        pulse = mount.pulse_guide(Direction.NORTH, 500)
    finally:
        mount.unpark()
        mount.track()
    assert pulse.applied_ms == 0.0
    assert pulse.requested_ms == 500
    assert pulse.note.startswith("refused by the mount:")
    assert "parked" in pulse.note


@pytest.mark.parametrize(
    ("side", "name"),
    [(PierSide.pierWest, "west"), (PierSide.pierUnknown, "unknown"), (PierSide.pierEast, "east")],
)
def test_pier_side(mount, direct, side, name):
    direct.SideOfPier = side
    assert mount.pier_side() == name


def test_connect_refuses_a_mount_that_cannot_pulse_guide(tmp_path):
    config = write_config(tmp_path / "no-guiding.yaml", canpulseguide=False)
    with running_alpaca(config) as server:
        mount = AlpacaMount(server.address, 0, timeout=5.0)
        with pytest.raises(MountError, match="cannot pulse-guide") as error:
            mount.connect()
        assert f"{server.address} device 0" in str(error.value)
        mount.close()


@pytest.mark.filterwarnings("ignore:.*is parked:donutguide.errors.DonutguideWarning")
def test_a_stopped_server_is_a_mount_error_and_a_restart_recovers():
    with running_alpaca() as server:
        mount = AlpacaMount(server.address, 0, timeout=2.0)
        mount.connect()
        server.stop()
        with pytest.raises(MountError, match="could not be reached while reading Declination"):
            mount.declination()
        with pytest.raises(MountError) as error:
            mount.pulse_guide(Direction.NORTH, 100)
        message = str(error.value)
        assert server.address in message and "HTTPConnectionPool" not in message
        mount.close()
        mount.close()  # closing twice, or with the server gone, never raises
        server.start()
        mount.connect()
        assert isinstance(mount.declination(), float)


def test_a_server_that_does_not_answer_is_a_mount_error_after_the_timeout(server, mount):
    impatient = AlpacaMount(server.address, 0, timeout=1.0)
    server.pause()
    try:
        with pytest.raises(MountError, match="did not answer within 1 s while reading Declination"):
            impatient.declination()
    finally:
        server.resume()
        impatient.close()
    assert isinstance(mount.declination(), float)
