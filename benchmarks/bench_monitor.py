"""The monitor's cost to the guider's machine: answering ``/api/frames?since=0`` for a
night of frames, as records made into JSON at each request (the way before snapshots)
against the snapshots joined, and the status made at each request against once a version.

Run by hand: ``python benchmarks/bench_monitor.py [frames]``.
"""

from __future__ import annotations

import json
import sys
import time

from donutguide.guide.events import Correction, FrameMeasured
from donutguide.measure.shift import Shift
from donutguide.serve.monitor.state import MonitorState


def _night(count: int) -> MonitorState:
    state = MonitorState()
    for k in range(1, count + 1):
        shift = Shift(0.01 * (k % 7), -0.02 * (k % 5), sigma_x=0.01, sigma_y=0.01)
        axes = (Correction("ra", "pid", 20.0, 20.0, 20.0, "W"), Correction("dec", "pid", 0.0))
        state.apply(
            FrameMeasured(k, k, f"f{k}.fits", float(k), 1.0, "guiding", shift, corrections=axes)
        )
    return state


def _per_call(action, repeat: int = 20) -> float:
    start = time.perf_counter()
    for _ in range(repeat):
        action()
    return (time.perf_counter() - start) / repeat


def main(count: int = 4000) -> None:
    state = _night(count)
    dumped = _per_call(lambda: json.dumps(state.frames_since(0), allow_nan=False).encode())
    joined = _per_call(lambda: state.frames_json(0))
    status_made = _per_call(lambda: json.dumps(state.status()).encode())
    state.status_json()
    status_kept = _per_call(state.status_json)
    print(f"{count} frames            per request   ratio")
    print(f"frames, made each time  {dumped * 1e3:8.2f} ms")
    print(f"frames, snapshots       {joined * 1e3:8.2f} ms   {dumped / joined:5.1f}x")
    print(f"status, to JSON each    {status_made * 1e3:8.2f} ms")
    ratio = status_made / status_kept
    print(f"status, once a version  {status_kept * 1e3:8.3f} ms   {ratio:5.0f}x")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 4000)
