"""The guider's `StarLost` (the reference's stars gone while guiding) reaches a PHD2 client
on the real event server as PHD2's ``StarLost``, with PHD2's fields, and an ``Alert``."""

from __future__ import annotations

from dataclasses import replace

import pytest

from donutguide.guide import events as ev
from donutguide.serve.phd2_server import Phd2Server
from donutguide.settings import ControlSettings
from donutguide.sources import SimulatedCamera
from tests.guide.test_remote import Rig
from tests.serve.phd2_wire import Wire

_FIELDS = {"Frame", "Time", "StarMass", "SNR", "HFD", "AvgDist", "ErrorCode", "Status"}


@pytest.mark.parametrize("policy", ["wait", "reacquire"])
def test_stars_lost_while_guiding_are_a_phd2_star_lost_and_an_alert(tmp_path, policy):
    rig = Rig(tmp_path, replace(ControlSettings(), star_lost=policy))
    with Phd2Server(rig.control, rig.guider.events, port=0) as server:
        wire = Wire(server.port).caught_up()
        try:
            rig.frames(6)
            other = SimulatedCamera(rig.mount, angle=20.0, exposure=10.0, readout=2.0, seed=9)
            for _ in range(4):
                frame, truth = other.expose()
                rig.guider.step(frame, truth["start"], other.exposure)
            (lost,) = rig.of(ev.StarLost)
            told = wire.event("StarLost")
            while told["Frame"] != lost.number:  # frames refused before the loss was sure
                told = wire.event("StarLost")
            alert = wire.event("Alert")
        finally:
            wire.close()
    assert set(told) >= _FIELDS and told["Status"] == lost.message
    assert told["Time"] > 0 and told["ErrorCode"] != 0
    assert "lost" in alert["Msg"] and alert["Type"] == "warning"
    later = [e for e in wire.events if e["Event"] == "StarLost"]
    assert all(e["Frame"] != lost.number for e in later)  # one StarLost for that frame
