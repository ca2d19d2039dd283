"""How close the simulator's nights are to real ones: noise floor and slow-error spectrum.

Run by hand: ``python benchmarks/bench_realism.py`` (under a minute). For each real PHD2
guide log in ``tests/data/guiding/`` the open-loop error is rebuilt (raw distance plus
the pulses sent before, `donutguide.guide.replay.rebuild`), in arcsec; the simulated
``small`` night (seeing's tip-tilt, gusts, a wandering four-harmonic worm error, polar
drift) is sampled unguided at the same exposure and cadence, from its true pointing
and image motion (no rendering). Printed per axis: the frame-to-frame noise floor (RMS
of successive differences over sqrt 2) and the RMS in bands of period (drift removed).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from donutguide.guide.motion_stats import band_rms, noise_floor
from donutguide.guide.replay import read_guide_log
from donutguide.guide.replay.rebuild import rebuild
from donutguide.mounts.simulated import SimulatedMount
from donutguide.night import NIGHTS

LOGS = Path(__file__).resolve().parent.parent / "tests" / "data" / "guiding"
BANDS = ((10.0, 60.0), (60.0, 300.0), (300.0, 1200.0))


def _simulated(exposure: float, cadence: float, span: float) -> tuple:
    """Times and the open-loop (ra, dec) arcsec of the 'small' night, unguided."""
    night = NIGHTS["small"]
    night = dataclasses.replace(
        night,
        mount=dataclasses.replace(
            night.mount, periodic=dataclasses.replace(night.mount.periodic, seed=7)
        ),
    )
    mount = SimulatedMount(night.mount)
    starts = np.arange(0.0, span, cadence)
    ra, dec = [], []
    for start in starts:
        moments = start + (np.arange(8) + 0.5) * exposure / 8
        pointing = np.mean(mount.error(moments), axis=1)
        seen = np.sum([m.mean(start, start + exposure) for m in night.motion], axis=0)
        ra.append(pointing[0] + seen[0])
        dec.append(pointing[1] + seen[1])
    return starts, np.array(ra), np.array(dec)


def _row(label: str, t: np.ndarray, ra: np.ndarray, dec: np.ndarray) -> str:
    cells = [f"{noise_floor(ra):6.2f} {noise_floor(dec):6.2f}"]
    for low, high in BANDS:
        cells.append(f"{band_rms(t, ra, low, high):6.2f} {band_rms(t, dec, low, high):6.2f}")
    return f"{label:34s} " + "   ".join(cells)


def main() -> None:
    header = "   ".join(
        ["floor RA  Dec"] + [f"{low:.0f}-{high:.0f} s RA  Dec" for low, high in BANDS]
    )
    print(f"open-loop error, arcsec RMS per axis\n{'night':34s} {header}")
    for path in sorted(LOGS.glob("*.txt*")):
        for k, section in enumerate(read_guide_log(path).sections):
            if section.frames < 300:
                continue
            loop = rebuild(section)
            scale = section.plate_scale
            t = section.time
            name = path.name.split(".")[0].replace("phd2-performance-", "")
            label = f"real {name} #{k} {section.exposure:g}s {t[-1] / 60:.0f}min"
            print(_row(label, t, loop.ra * scale, loop.dec * scale))
            cadence = float(np.median(np.diff(t)))
            st, sra, sdec = _simulated(section.exposure, cadence, float(t[-1]))
            print(_row("  simulated 'small', same cadence", st, sra, sdec))


if __name__ == "__main__":
    main()
