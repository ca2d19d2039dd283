"""Throughput of `donutguide align` on a real night, against the original donuts.

Run by hand: ``python benchmarks/bench_align.py [FOLDER]`` (default: the 142
MicroObservatory frames in ../shared/data/real). Prints frames per second for the
local run with 1 and 2 processes, a Dask LocalCluster with 1 and 2 workers, and
the original donuts measuring the same frames in one loop.
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

from donutguide.align import group_frames
from donutguide.align.cluster import align_group_on
from donutguide.align.run import align_group
from donutguide.align.series import discover
from donutguide.io import read_frame

DEFAULT = Path(__file__).resolve().parents[2] / "shared/data/real/microobservatory-hatp32"


def _rate(label: str, count: int, seconds: float) -> None:
    print(f"  {label:34s} {count / seconds:8.1f} frames/s  ({seconds:6.2f} s)", flush=True)


def main() -> None:
    folder = Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT
    groups, _ = group_frames(discover([str(folder)]))
    group = max(groups, key=lambda g: len(g.members))
    count = len(group.members)
    reference = read_frame(group.members[0].path).data
    print(f"{count} frames of {group.label} from {folder}")
    for jobs in (1, 2):
        start = time.perf_counter()
        align_group(group, reference, {}, jobs=jobs)
        _rate(f"donutguide, {jobs} process(es)", count, time.perf_counter() - start)
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        print("  (dask not installed: no cluster rows)")
    else:
        for workers in (1, 2):
            with (
                LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    dashboard_address=None,
                    host="127.0.0.1",
                ) as cluster,
                Client(cluster) as client,
            ):
                client.run(lambda: None)
                start = time.perf_counter()
                align_group_on(client, group, reference, {})
                _rate(
                    f"donutguide on Dask, {workers} worker(s)", count, time.perf_counter() - start
                )
    try:
        from donuts import Donuts
    except ImportError:
        print("  (donuts not installed)")
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        start = time.perf_counter()
        donuts = Donuts(str(group.members[0].path), exposure="EXPTIME")
        for member in group.members:
            donuts.measure_shift(str(member.path))
        _rate("donuts 0.4.0, one loop", count, time.perf_counter() - start)


if __name__ == "__main__":
    main()
