"""The web monitor as the guide command starts it: from the configuration and its options."""

from __future__ import annotations

import json
import socket
import urllib.request

import pytest
import typer

from donutguide.commands.monitor import serving_monitor
from donutguide.config import Config, RunConfig
from donutguide.guide.events import EventBus, StateChanged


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


def test_a_port_already_taken_is_one_clear_message_before_the_night(capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with (
            pytest.raises(typer.Exit) as stopped,
            serving_monitor(EventBus(), Config(run=RunConfig(monitor_port=port))),
        ):
            pytest.fail("the block must not run")
    assert stopped.value.exit_code == 2
    error = capsys.readouterr().err
    assert f"error: the monitor cannot listen on 127.0.0.1:{port}: Address already in use" in error
    assert "--monitor-port" in error
