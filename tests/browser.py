"""A real browser for the tests: Debian's headless Chromium driven by selenium.

The test that asks for one skips, saying why, where Chromium, its driver or
selenium is absent (``.ci/run`` installs them and fails on any skip).
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile

import pytest

__all__ = ["chromium", "text_becomes"]

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
_FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-dev-shm-usage",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--window-size=1400,900",
)


@contextlib.contextmanager
def chromium():
    """A selenium WebDriver of a fresh headless Chromium (own profile), quit on exit."""
    missing = [path for path in (CHROMIUM, CHROMEDRIVER) if shutil.which(path) is None]
    if missing:
        pytest.skip(
            f"{' and '.join(missing)} not found (Debian: apt-get install chromium chromium-driver)"
        )
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is in the test extra")
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    with tempfile.TemporaryDirectory(prefix="donutguide-chromium-") as profile:
        options = Options()
        options.binary_location = CHROMIUM
        for flag in (*_FLAGS, f"--user-data-dir={profile}"):
            options.add_argument(flag)
        options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
        driver = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))
        try:
            yield driver
        finally:
            driver.quit()


def text_becomes(driver, element_id: str, text: str, timeout: float = 20.0) -> None:
    """Wait until the page's element ``#element_id`` reads ``text``."""
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(driver, timeout).until(
        lambda d: d.find_element("id", element_id).text == text,
        message=f"#{element_id} did not read {text!r}",
    )
