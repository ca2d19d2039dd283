"""Shared fixtures: the real-frame folder, bundled data, and the no-skip rule.

Tests that need ``../shared/data/real`` carry the ``realdata`` marker and skip,
saying why, where it is absent. With ``DONUTGUIDE_NO_SKIP=1`` (set by
``.ci/run``) any skipped test fails the run instead, so nothing is skipped
silently in CI.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
REAL = Path(os.environ.get("DONUTGUIDE_REAL_DATA", ROOT.parent / "shared" / "data" / "real"))

_skipped: list[str] = []

SLOW = (  # whole nights, real servers, browsers, the CLI run again and again: minutes
    "tests/paper/",
    "tests/faults/",
    "tests/compat/",
    "tests/test_demo.py",
    "tests/test_cli_options.py",
    "tests/serve/test_browser.py",
    "tests/serve/test_browser_views.py",
    "tests/serve/test_simulate_browser.py",
    "tests/serve/test_guide_monitor.py",
    "tests/serve/test_replay.py",
    "tests/serve/test_phd2_client.py",
    "tests/guide/test_simulate.py",
    "tests/guide/test_guide_cli.py",
    "tests/guide/test_real_servers.py",
    "tests/guide/test_real_calibration.py",
    "tests/align/test_align_cli.py",
    "tests/align/test_align_comforts.py",
    "tests/align/test_cluster.py",
)
"""Test files (or folders) marked ``slow``: ``pytest -m "not slow"`` leaves them out (the
quick subset of the README); CI runs everything. Tests of real servers (``indi``,
``alpaca``) are slow too."""


def pytest_collection_modifyitems(config, items):
    for item in items:
        where = Path(str(item.path)).resolve().relative_to(ROOT).as_posix()
        named = any(where.startswith(prefix) for prefix in SLOW)
        if named or item.get_closest_marker("indi") or item.get_closest_marker("alpaca"):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def real() -> Path:
    """The folder of real telescope frames (skips the test where it is absent)."""
    if not (REAL / "MANIFEST.md").is_file():
        pytest.skip(f"real frames not found at {REAL} (set DONUTGUIDE_REAL_DATA)")
    return REAL


@pytest.fixture(scope="session")
def data() -> Path:
    """The small real frames bundled with the tests."""
    return DATA


def pytest_runtest_logreport(report):
    if report.skipped:
        _skipped.append(report.nodeid)


def pytest_sessionfinish(session, exitstatus):
    if os.environ.get("DONUTGUIDE_NO_SKIP") == "1" and _skipped:
        reporter = session.config.pluginmanager.get_plugin("terminalreporter")
        if reporter is not None:
            reporter.write_line(
                f"DONUTGUIDE_NO_SKIP=1 but {len(_skipped)} test(s) were skipped: "
                + ", ".join(_skipped[:10]),
                red=True,
            )
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
