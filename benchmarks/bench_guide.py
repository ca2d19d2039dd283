"""How well the simulated nights are guided, cadence by cadence.

Run by hand: ``python benchmarks/bench_guide.py`` (a few minutes). Each row is
one simulated night rendered at one frame cadence (1, 2, 5, 25 and 60 s) and guided
three ways: by the default controller (prediction), by the original deployment's
plain PID, and not at all. The night is ``small`` (what real nights have: seeing's
tip-tilt for the exposure and a 0.2 m aperture, gusts, a four-harmonic worm error
wandering in phase, polar drift, Dec gear play and stiction); ``--night default``
runs the ``demo``'s night at the same cadences. The stars' true offsets from the
reference (not the measured ones) give the RMS, and the mean over the second half
(once the periodic error is learnt) the bias the controller leaves. The controller's
own time per frame is printed beside the measurement's.

Measured on the ``small`` night (true RMS, px; 1"/px): 1 s 0.603 prediction / 0.715 PID /
6.9 unguided; 2 s 0.596 / 0.616 / 10.8; 5 s 0.587 / 0.606 / 21.1; 25 s 0.772 / 1.242 / 65.7;
60 s 1.317 / 2.359 / 139. The seeing's tip-tilt alone is 0.42-0.15" per axis (exposures 0.8-48 s).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from donutguide.guide import control
from donutguide.night import NIGHTS, simulate_night, with_plain_pid
from donutguide.settings import ControlSettings

CASES = (  # cadence (s), hours: a few hundred frames each
    (1.0, 0.15),
    (2.0, 0.25),
    (5.0, 0.5),
    (25.0, 1.5),
    (60.0, 3.0),
)


def _timed_decisions() -> list[float]:
    """Wrap the controller's decision so that its time per frame is kept."""
    spent: list[float] = []
    decide = control.Controller.decide

    def timed(self, *args, **kwargs):
        start = time.perf_counter()
        out = decide(self, *args, **kwargs)
        spent.append(time.perf_counter() - start)
        return out

    control.Controller.decide = timed
    return spent


def _row(label: str, true: np.ndarray) -> str:
    rms = np.sqrt(np.mean(true**2, axis=0))
    bias = np.mean(true[true.shape[0] // 2 :], axis=0)
    total = float(np.sqrt(np.mean(np.sum(true**2, axis=1))))
    return (
        f"    {label:12s} {total:7.3f} {rms[0]:7.3f} {rms[1]:7.3f} {bias[0]:+8.3f} {bias[1]:+8.3f}"
    )


def run_case(name: str, cadence: float, hours: float, spent: list[float]) -> list[str]:
    """Rows of one night at one cadence: predictive, plain PID, unguided."""
    base = NIGHTS[name]
    night = dataclasses.replace(base, exposure=0.8 * cadence, readout=0.2 * cadence, hours=hours)
    lines = [f"\n{name} night, a frame every {cadence:g} s, {hours:g} h"]
    folder = Path(tempfile.mkdtemp(prefix="bench-guide-"))
    spent.clear()
    start = time.perf_counter()
    guided = simulate_night(night, folder / "guided", control=ControlSettings())
    elapsed = time.perf_counter() - start
    controller_ms = 1e3 * float(np.mean(spent)) if spent else float("nan")
    frames = len(guided.truth["guided"]) + len(guided.truth["unguided"])
    pid = simulate_night(night, folder / "pid", control=with_plain_pid(), runs=("guided",))
    lines.append(_row("prediction", guided.truth["guided"]))
    lines.append(_row("plain PID", pid.truth["guided"]))
    lines.append(_row("unguided", guided.truth["unguided"]))
    lines.append(
        f"    controller {controller_ms:.2f} ms a frame; the whole step "
        f"(render, measure, decide) {1e3 * elapsed / frames:.1f} ms"
    )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the first case only")
    parser.add_argument("--night", default="small", choices=sorted(NIGHTS), help="which night")
    parser.add_argument(
        "--cadence", type=float, action="append", help="only these cadences (s; repeatable)"
    )
    args = parser.parse_args()
    spent = _timed_decisions()
    print(
        "True star offsets (px): RMS over the night and, per axis, RMS and the mean of the"
        " second half\n"
        f"    {'':12s} {'rms':>7s} {'rms x':>7s} {'rms y':>7s} {'bias x':>8s} {'bias y':>8s}"
    )
    cases = CASES[:1] if args.quick else CASES
    if args.cadence:
        cases = [case for case in CASES if case[0] in args.cadence]
    for cadence, hours in cases:
        print("\n".join(run_case(args.night, cadence, hours, spent)))
        sys.stdout.flush()


if __name__ == "__main__":
    main()
