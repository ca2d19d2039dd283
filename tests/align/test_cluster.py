"""Alignment on a real Dask cluster (a LocalCluster of worker processes)."""

from __future__ import annotations

import shutil

import pytest
from astropy.table import Table

from donutguide import measure_shift
from donutguide.align import group_frames
from donutguide.align.cluster import align_group_on
from donutguide.align.run import align_group
from donutguide.io import read_frame
from tests.helpers import run_cli

distributed = pytest.importorskip("dask.distributed")


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(  # a free dashboard port: 8787 may be another run's
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address="127.0.0.1:0",
        host="127.0.0.1",
    ) as local:
        yield local


def test_the_cluster_gives_the_same_rows_as_the_local_run(cluster, data, tmp_path):
    for k in (1, 2, 3):
        shutil.copy(data / f"J17490840-00{k}.fit.gz", tmp_path)
    groups, _ = group_frames(sorted(tmp_path.glob("*.gz")))
    group = groups[0]
    reference = read_frame(group.members[0].path).data
    local = align_group(group, reference, {}, jobs=1)
    with distributed.Client(cluster) as client:
        remote = align_group_on(client, group, reference, {})
    assert [r.file for r in remote] == [r.file for r in local]
    assert all(abs(a.x - b.x) < 1e-9 and a.ok == b.ok for a, b in zip(remote, local, strict=True))


def test_the_command_line_takes_a_scheduler(cluster, data, tmp_path):
    for k in (1, 2):
        shutil.copy(data / f"J17490840-00{k}.fit.gz", tmp_path)
    result = run_cli(
        "align", tmp_path, "-o", tmp_path / "s.csv", "--scheduler", cluster.scheduler_address
    )
    assert result.returncode == 0, result.stderr
    table = Table.read(tmp_path / "s.csv", format="ascii.csv")
    local = measure_shift(data / "J17490840-001.fit.gz", data / "J17490840-002.fit.gz")
    assert len(table) == 2 and abs(table["x"][1] - local.x) < 1e-9


def test_an_unreachable_scheduler_is_one_clear_line(tmp_path, data):
    shutil.copy(data / "J17490840-001.fit.gz", tmp_path)
    result = run_cli(
        "align", tmp_path, "-o", tmp_path / "s.csv", "--scheduler", "tcp://127.0.0.1:9"
    )
    assert result.returncode == 2 and "cannot reach the Dask scheduler" in result.stderr
