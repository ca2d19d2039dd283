"""The original donuts 0.4.0 test suite, run unchanged against the drop-in.

The suite ships in the installed ``donuts`` wheel (``donuts/tests/``). It is run
twice in the same offline setup: against a copy of the original package, and
against a package named ``donuts`` that maps to `donutguide.compat` (``shim/``).
Its frames are fetched over HTTP as the suite does, through a proxy on 127.0.0.1
that answers with the NITES frames bundled in ``tests/data`` (the NGTS frames it
also asks for are not public any more: those requests get 404, for both). The
drop-in must pass every test the original passes, leaving out only the tests of
the original's internal ``Image`` class.
"""

from __future__ import annotations

import gzip
import importlib.util
import os
import shutil
import subprocess
import sys
import threading
import xml.etree.ElementTree as ET
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import urlsplit

import pytest

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
INTERNAL = "test_image.py"  # the original's Image class: not part of the drop-in


def _frames_handler(data: Path):
    class Frames(BaseHTTPRequestHandler):
        def do_GET(self):
            name = Path(urlsplit(self.path).path).name
            source = data / f"{name}.gz"
            if not name or not source.is_file():
                self.send_error(404, f"{name} is not among the local frames")
                return
            body = gzip.decompress(source.read_bytes())
            self.send_response(200)
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args):
            pass

    return Frames


@pytest.fixture(scope="module")
def proxy(data):
    """An HTTP proxy on 127.0.0.1 that serves the bundled NITES frames by name."""
    server = ThreadingHTTPServer(("127.0.0.1", 0), _frames_handler(data))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join()


def _original_package() -> Path:
    spec = importlib.util.find_spec("donuts")
    if spec is None or spec.origin is None:
        pytest.fail("the original donuts 0.4.0 is not installed (pip install donuts==0.4.0)")
    return Path(spec.origin).parent


def _run_suite(package: Path, work: Path, proxy: str) -> dict[str, str]:
    """Run ``package``'s copy of the suite; return each test's outcome."""
    cache = work / "xdg"
    (cache / "astropy").mkdir(parents=True)
    (work / "pytest.ini").write_text("[pytest]\n")
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(package.parent), str(HERE), str(ROOT / "src")]),
        "http_proxy": proxy,
        "HTTP_PROXY": proxy,
        "no_proxy": "",
        "XDG_CACHE_HOME": str(cache),
        "XDG_CONFIG_HOME": str(cache),
        "PYTHONDONTWRITEBYTECODE": "1",
    }
    report = work / "report.xml"
    command = [
        sys.executable, "-m", "pytest", "-p", "donuts_standins", "-p", "no:cacheprovider",
        "-c", str(work / "pytest.ini"), "--rootdir", str(package.parent), "-q",
        f"--ignore={package / 'tests' / INTERNAL}", f"--junitxml={report}",
        str(package / "tests"),
    ]  # fmt: skip
    done = subprocess.run(command, env=env, cwd=work, capture_output=True, text=True, timeout=900)
    if not report.is_file():
        pytest.fail(f"the suite did not run:\n{done.stdout}\n{done.stderr}")
    outcomes = {}
    for case in ET.parse(report).getroot().iter("testcase"):
        bad = [child for child in case if child.tag in ("failure", "error", "skipped")]
        name = f"{case.get('classname')}::{case.get('name')}"
        outcomes[name] = f"{bad[0].tag}: {bad[0].get('message')}" if bad else "passed"
    return outcomes


def test_the_drop_in_passes_every_test_the_original_passes(tmp_path, proxy):
    original = _original_package()
    mine = tmp_path / "original" / "donuts"
    shutil.copytree(original, mine, ignore=shutil.ignore_patterns("__pycache__"))
    shim = tmp_path / "shim" / "donuts"
    skip = shutil.ignore_patterns("__pycache__")
    shutil.copytree(HERE / "shim" / "donuts", shim, ignore=skip)
    shutil.copytree(original / "tests", shim / "tests", ignore=skip)
    (tmp_path / "run-original").mkdir()
    (tmp_path / "run-shim").mkdir()
    theirs = _run_suite(mine, tmp_path / "run-original", proxy)
    ours = _run_suite(shim, tmp_path / "run-shim", proxy)
    passed = sorted(name for name, outcome in theirs.items() if outcome == "passed")
    # the NITES integration test, the missing file and the synthetic offsets are among them
    assert "donuts.tests.test_integration2::test_full_integration2" in passed
    assert "donuts.tests.test_read_image::test_open_invalid_filename" in passed
    assert sum("test_known_offset" in name for name in passed) == 5
    failed = {name: ours.get(name, "not run") for name in passed if ours.get(name) != "passed"}
    assert not failed, f"the original passes these but the drop-in does not: {failed}"
    assert set(ours) == set(theirs)
    # what the original fails offline, it fails for want of the NGTS frames only
    unserved = [outcome for outcome in theirs.values() if outcome != "passed"]
    assert unserved and all("404" in outcome for outcome in unserved), unserved
