"""`AlpacaCamera` on the real ``alpaca-simulators`` camera, with a local star catalogue.

The simulator renders its camera's frames through cabaret from a Gaia query; cabaret
also reads a local SQLite catalogue (a ``gaia_sources`` table with ``ra``, ``dec`` and
``phot_g_mean_mag``) named by the simulator's ``tap_source`` setting, so the frames
hold stars with no network. Telescope 0 is synced onto the catalogue's field.
"""

from __future__ import annotations

import contextlib
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from donutguide import measure_shift
from donutguide.sources.alpaca_camera import AlpacaCamera
from donutguide.sources.camera import Readout, Subframe
from tests.alpaca_server import running_alpaca, write_config

pytestmark = pytest.mark.alpaca

RA_HOURS, DEC = 10.0, 30.0


def _catalogue(path: Path) -> Path:
    """A synthetic field of 80 stars around (RA_HOURS, DEC), as cabaret reads it."""
    rng = np.random.default_rng(7)
    ra = RA_HOURS * 15.0 + rng.uniform(-0.05, 0.05, 80) / np.cos(np.radians(DEC))
    dec = DEC + rng.uniform(-0.05, 0.05, 80)
    magnitude = rng.uniform(10.0, 14.0, 80)
    rows = [(float(a), float(d), float(m)) for a, d, m in zip(ra, dec, magnitude, strict=True)]
    with contextlib.closing(sqlite3.connect(path)) as db, db:
        db.execute("CREATE TABLE gaia_sources (ra REAL, dec REAL, phot_g_mean_mag REAL)")
        db.executemany("INSERT INTO gaia_sources VALUES (?, ?, ?)", rows)
    return path


def _config(folder: Path) -> Path:
    import yaml

    path = write_config(folder / "simulator.yaml")
    config = yaml.safe_load(path.read_text(encoding="utf-8"))
    config["tap_source"] = str(_catalogue(folder / "stars.db"))
    path.write_text(yaml.safe_dump(config), encoding="utf-8")
    return path


def _point(address: str) -> None:
    from alpaca.telescope import Telescope

    telescope = Telescope(address, 0)
    telescope.Connected = True
    telescope.Unpark()
    telescope.Tracking = True
    telescope.SyncToCoordinates(RA_HOURS, DEC)


def _expose(camera: AlpacaCamera, readout: Readout, duration: float = 0.5) -> np.ndarray:
    camera.start(duration, readout)
    return camera.wait(duration + 60.0).data.astype(float)


class _Spy:
    """Records the PUT requests (their last path part and form data) a session sends."""

    def __init__(self, session):
        self.request, self.sent = session.request, []
        session.request = self

    def __call__(self, method, url, **kwargs):
        if method.upper() == "PUT":
            data = {
                k: v for k, v in (kwargs.get("data") or {}).items() if not k.startswith("Client")
            }
            self.sent.append((url.rsplit("/", 1)[-1], data))
        return self.request(method, url, **kwargs)

    def names(self) -> list[str]:
        names, self.sent = [name for name, _ in self.sent], []
        return names


def test_exposure_binning_subframe_and_imagebytes(tmp_path):
    with running_alpaca(_config(tmp_path)) as server:
        _point(server.address)
        camera = AlpacaCamera(server.address, 0)
        camera.connect()
        spy = _Spy(camera.session)
        width, height = camera.sensor()
        full = _expose(camera, Readout(1))
        assert full.shape == (height, width)
        assert camera.image_bytes  # the simulator answers in ImageBytes
        assert full.max() > np.median(full) + 500  # stars from the local catalogue
        spy.names()

        binned = _expose(camera, Readout(2))
        assert binned.shape == (height // 2, width // 2)
        assert spy.names() == ["binx", "biny", "startx", "starty", "numx", "numy", "startexposure"]

        box = Subframe(x=256, y=128, width=512, height=384)
        sub = _expose(camera, Readout(2, box))
        assert sub.shape == (192, 256)
        sent = dict(spy.sent[:-1])
        assert spy.names() == ["startx", "starty", "numx", "numy", "startexposure"]
        assert [sent[n] for n in ("startx", "starty", "numx", "numy")] == [
            {"StartX": 128},
            {"StartY": 64},
            {"NumX": 256},
            {"NumY": 192},
        ]
        # this simulator renders NumX x NumY about the pointing (it ignores StartX/Y):
        # the sub-frame is the binned frame's centre
        same = measure_shift(binned[160:352, 128:384], sub)
        assert same.ok and abs(same.x) < 0.3 and abs(same.y) < 0.3, same

        # sent only when they change: the same readout again sends the exposure only
        assert _expose(camera, Readout(2, box)).shape == sub.shape
        assert spy.names() == ["startexposure"]
        _expose(camera, Readout(2, box, gain=3))
        assert spy.names() == ["gain", "startexposure"]
