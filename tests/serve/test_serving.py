"""The web monitor as the guide command starts it: from the configuration and its options."""

from __future__ import annotations

import json
import socket
import urllib.request

import pytest
import typer

from donutguide.commands.monitor import serving_monitor
from donutguide.config import Config, RunConfig
from donutguide.guide.events import Alert, EventBus, StateChanged
from donutguide.guide.store import Store
from donutguide.serve.monitor.server import is_loopback
from tests.helpers import run_cli


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_port_0_serves_nothing():
    config = Config(run=RunConfig(monitor_port=0))
    with serving_monitor(EventBus(), config) as monitor:
        assert monitor is None


def test_the_option_overrides_the_configuration_and_the_port_is_let_go_after(capsys):
    bus, port = EventBus(), _free_port()
    config = Config(run=RunConfig(monitor_port=0))  # off in the file, on from the option
    with serving_monitor(bus, config, port=port) as monitor:
        assert monitor.url == f"http://127.0.0.1:{port}/"
        bus.publish(StateChanged("guiding", "pull-in"))
        with urllib.request.urlopen(monitor.url + "api/status", timeout=10) as answer:
            assert json.load(answer)["plate_scale"] == 1.0  # camera.plate_scale
    assert f"monitor: http://127.0.0.1:{port}/" in capsys.readouterr().out
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.1", port), timeout=2).close()


def _taken():
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    return taken, taken.getsockname()[1]


def test_a_configured_port_already_taken_is_warned_of_and_the_night_guided_without_the_page(
    capsys,
):
    bus, heard = EventBus(), []
    bus.subscribe(heard.append)
    taken, port = _taken()
    with taken, serving_monitor(bus, Config(run=RunConfig(monitor_port=port))) as monitor:
        assert monitor is None
    said = f"the monitor cannot listen on 127.0.0.1:{port}: Address already in use (is another"
    assert f"warning: {said}" in capsys.readouterr().out
    (alert,) = heard
    assert isinstance(alert, Alert) and alert.level == "warning"
    assert said in alert.message and alert.message.endswith("guiding on without it")


def test_a_port_asked_for_on_the_command_line_and_taken_ends_it_with_one_message(capsys):
    taken, port = _taken()
    with taken, pytest.raises(typer.Exit) as stopped:
        with serving_monitor(EventBus(), Config(), port=port):
            pytest.fail("the night must not start")
    assert stopped.value.exit_code == 2
    error = capsys.readouterr().err
    assert f"error: the monitor cannot listen on 127.0.0.1:{port}: Address already in use" in error
    assert "--monitor-port" in error


@pytest.mark.parametrize(
    ("host", "local"),
    [
        ("127.0.0.1", True),
        ("::1", True),
        ("localhost", True),
        ("0.0.0.0", False),
        ("192.168.1.20", False),
        ("observatory.lan", False),
    ],
)
def test_which_addresses_are_this_computer_only(host, local):
    """Those that are not are warned of (not tried here: a test listens on 127.0.0.1 only)."""
    assert is_loopback(host) is local


def test_donutguide_monitor_on_a_port_already_taken_is_one_clear_message(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        log = Store(tmp_path / "guide.sqlite")
        log.start_run({})
        log.close()
        result = run_cli("monitor", tmp_path, "--port", port)
    assert result.returncode == 2
    assert f"error: the monitor cannot listen on 127.0.0.1:{port}" in result.stderr
