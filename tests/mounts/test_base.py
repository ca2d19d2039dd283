"""The Mount protocol's defaults, and every backend deriving from them."""

from __future__ import annotations

import pytest

from donutguide.mounts import (
    AlpacaMount,
    DryRunMount,
    IndiMount,
    MountBase,
    MountNotice,
    ReconnectingMount,
    SimulatedMount,
)
from donutguide.mounts.base import MountError


@pytest.mark.parametrize(
    "backend", [AlpacaMount, DryRunMount, IndiMount, ReconnectingMount, SimulatedMount]
)
def test_every_backend_has_the_whole_protocol(backend):
    assert issubclass(backend, MountBase)
    for name in ("connect", "close", "check", "wait_pulses", "news", "listen", "relay"):
        assert callable(getattr(backend, name)), name


def test_a_plain_mount_never_reconnects_and_its_driver_says_nothing():
    mount = SimulatedMount()
    heard: list[MountNotice] = []
    mount.listen(heard.append)
    assert mount.connect() is mount
    assert mount.check() == mount.connections == 0
    assert mount.wait_pulses(0.0) is True
    mount.relay()
    assert heard == []
    mount.close()


def test_a_reconnecting_mount_tells_its_listener_lost_and_back():
    clock = [0.0]
    backend = DryRunMount()
    failing = [True]

    def open_mount():
        if failing[0]:
            raise MountError("no answer")
        return backend

    words: list[str] = []
    notices: list[MountNotice] = []
    mount = ReconnectingMount(open_mount, on_event=words.append, clock=lambda: clock[0])
    mount.listen(notices.append)
    assert mount.start() is False
    failing[0] = False
    clock[0] = 5.0
    assert mount.check() == 1
    assert [n.kind for n in notices] == ["lost", "back"]
    assert notices[1].away == 5.0
    assert words == [n.message for n in notices]
