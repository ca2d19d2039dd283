"""Stand-ins that let the original donuts 0.4.0 test suite run, unchanged, today.

Loaded with ``pytest -p donuts_standins``, for the original and for the drop-in
alike, so that both are judged in the same offline setup:

- astropy 8 no longer has ``astropy.tests.pytest_plugins`` (imported by the
  package's ``conftest.py``) nor ``astropy.tests.helper.remote_data`` (a marker);
- under numpy >= 1.12 the suite's synthetic generator drops every star, since a
  float index raises and the ``IndexError`` is swallowed: positions are truncated
  to int, as older numpy did.

The suite's frames are fetched over HTTP as the suite does; the test that runs it
points ``http_proxy`` at a server on 127.0.0.1 that answers with local copies.
"""

from __future__ import annotations

import sys
import types

import astropy.tests.helper
import pytest

astropy.tests.helper.remote_data = pytest.mark.remote_data
sys.modules.setdefault("astropy.tests.pytest_plugins", types.ModuleType("pytest_plugins"))


def pytest_configure(config) -> None:
    """Register the marker and make the synthetic generator place its stars."""
    config.addinivalue_line("markers", "remote_data: fetches the suite's frames over HTTP")
    from donuts.tests import synthetic_data

    generate_signals = synthetic_data.generate_signals

    def at_whole_pixels(shape, positions):
        return generate_signals(shape, [(int(x), int(y)) for x, y in positions])

    synthetic_data.generate_signals = at_whole_pixels
