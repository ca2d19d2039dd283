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
