"""The INDI backend against a real indiserver running the telescope simulator."""

from __future__ import annotations

import threading
import time

import pytest

from donutguide.mounts.base import Direction, MountError
from donutguide.mounts.indi import IndiMount
from donutguide.mounts.indi_client import IndiClient
from donutguide.mounts.reconnecting import ReconnectingMount
from tests.indi_server import point_west_of_meridian, running_indi

pytestmark = pytest.mark.indi

RA, DEC = 150.0, 60.0


@pytest.fixture(scope="module")
def server():
    with running_indi() as server:
        yield server


@pytest.fixture
def serial_server():
    """indiserver running LX200 Basic: a driver for a serial mount, here with no port."""
    with running_indi("indi_lx200basic") as server:
        yield server


@pytest.fixture
def mount(server):
    mount = IndiMount(server.address, timeout=10).connect()
    point_west_of_meridian(mount, RA, DEC)
    yield mount
    mount.close()


def _settled(mount: IndiMount) -> tuple[float, float]:
    """The pointing once the simulator has published the end of the last pulse."""
    assert mount.wait_pulses(30)
    time.sleep(1.0)  # the simulator moves and publishes at its poll
    return mount.pointing()


def test_connect_reads_the_standard_properties(mount):
    ra, dec = mount.pointing()
    assert abs(dec - DEC) < 0.01
    assert abs(ra - RA) < 0.1
    assert mount.guide_rates() == (0.5, 0.5)
    assert mount.declination() == pytest.approx(dec)
    assert mount.pier_side() in ("east", "west", "unknown")


def test_guide_rates_and_name_are_known_as_soon_as_connect_returns(server):
    mount = IndiMount(server.address, timeout=10).connect()
    try:
        assert mount.guide_rates() == (0.5, 0.5)  # GUIDE_RATE is the last property defined
        assert str(mount) == f"INDI device 'Telescope Simulator' at {server.address}"
    finally:
        mount.close()


def test_north_and_south_pulses_move_dec_by_rate_times_duration(mount):
    before = _settled(mount)
    pulse = mount.pulse_guide(Direction.NORTH, 2000)
    assert pulse.applied_ms == 2000 and mount.is_pulse_guiding()
    after = _settled(mount)
    assert (after[1] - before[1]) * 3600 == pytest.approx(2.0 * 0.5 * 15.041, rel=0.05)
    mount.pulse_guide(Direction.SOUTH, 2000)
    back = _settled(mount)
    assert (back[1] - before[1]) * 3600 == pytest.approx(0.0, abs=0.5)


def test_a_west_pulse_moves_the_pointing_west(mount):
    before = _settled(mount)
    mount.pulse_guide(Direction.WEST, 2000)
    after = _settled(mount)
    moved = (after[0] - before[0]) * 3600  # arcsec of RA
    assert moved == pytest.approx(-2.0 * 0.5 * 15.041, rel=0.15)  # West: RA decreases


def test_bad_durations_and_unknown_devices_are_refused(server, mount):
    with pytest.raises(MountError, match="> 0 ms"):
        mount.pulse_guide(Direction.NORTH, float("nan"))
    with pytest.raises(MountError, match="Telescope Simulator"):
        IndiMount(server.address, "No Such Mount", timeout=2).connect()


def test_a_bad_address_says_what_was_expected():
    with pytest.raises(MountError, match="host:port"):
        IndiMount("localhost", timeout=1)
    with pytest.raises(MountError, match="cannot connect"):
        IndiMount("unix:/nonexistent/indi.sock", timeout=1).connect()


def test_a_killed_server_is_an_error_then_a_reconnection(server):
    events = []
    mount = ReconnectingMount(
        lambda: IndiMount(server.address, timeout=5).connect(),
        backoff=(0.2, 1.0),
        on_event=events.append,
    ).connect()
    try:
        declination = mount.declination()
        server.stop()
        pulse = mount.pulse_guide(Direction.NORTH, 500)
        assert pulse.applied_ms == 0 and "not sent" in pulse.note
        assert mount.declination() == declination  # remembered while away
        assert any("mount lost" in e for e in events)
        server.start()
        deadline = time.monotonic() + 30
        while not mount.available and time.monotonic() < deadline:
            time.sleep(0.2)
        assert mount.available
        assert any("reconnected" in e for e in events)
        assert mount.pulse_guide(Direction.NORTH, 500).applied_ms == 500
    finally:
        mount.close()


def test_a_hung_server_is_an_error_after_the_timeout(server):
    mount = IndiMount(server.address, timeout=1.0).connect()
    server.pause()
    try:
        with pytest.raises(MountError, match="did not answer within 1 s"):
            mount.pulse_guide(Direction.NORTH, 100)
    finally:
        server.resume()
        mount.close()


def test_a_driver_that_cannot_open_its_port_is_an_error_at_once(serial_server):
    device = "LX200 Basic"
    setup = IndiClient(serial_server.address, timeout=10)
    setup.connect()
    try:  # a port that exists nowhere, and no search for others
        setup.wait(lambda: setup.vector(device, "DEVICE_AUTO_SEARCH"), "waiting for the driver")
        setup.send("Switch", device, "DEVICE_AUTO_SEARCH", {"INDI_DISABLED": True})
        setup.send("Text", device, "DEVICE_PORT", {"PORT": "/nonexistent/donutguide-tty"})
        setup.wait(
            lambda: setup.vector(device, "DEVICE_PORT").values["PORT"].startswith("/nonexistent"),
            "setting the port",
        )
    finally:
        setup.close()
    mount = IndiMount(serial_server.address, device, timeout=60)  # a timeout would take 60 s
    with pytest.raises(MountError, match="failed to connect") as caught:
        mount.connect()
    assert "/nonexistent/donutguide-tty" in str(caught.value)
    assert "did not answer" not in str(caught.value)
    assert not mount.client.connected
    reader = f"indi-reader {serial_server.address}"
    assert not any(t.name == reader and t.is_alive() for t in threading.enumerate())
