"""Spreading an archive over a Dask cluster.

The reference is sent to every worker once; each task is a file name, read by
the worker that measures it, so frames never travel through the client.
"""

from __future__ import annotations

import hashlib

import numpy as np

from donutguide.align.run import Row, _measure, _start, _worker
from donutguide.align.series import Group

__all__ = ["align_group_on"]


def _on_worker(member, label: str, token: str, reference, options: dict) -> Row:
    if _worker.get("token") != token:
        _start(reference, options)
        _worker["token"] = token
    return _measure(member, label)


def align_group_on(
    client, group: Group, reference: np.ndarray, options: dict, progress=lambda row: None
) -> list[Row]:
    """Measure every member of ``group`` on a ``dask.distributed.Client``; rows in order.

    ``progress`` is called with each row as it arrives.
    """
    from dask.distributed import as_completed

    token = hashlib.sha1(np.ascontiguousarray(reference).tobytes()).hexdigest()
    shared = client.scatter(reference, broadcast=True)
    futures = client.map(
        _on_worker,
        group.members,
        label=group.label,
        token=token,
        reference=shared,
        options=options,
        pure=False,
    )
    order = {future.key: k for k, future in enumerate(futures)}
    rows: list[Row | None] = [None] * len(futures)
    for future in as_completed(futures):
        row = future.result()
        rows[order[future.key]] = row
        progress(row)
    return rows  # type: ignore[return-value]
