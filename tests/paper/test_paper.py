"""`donutguide paper --quick` and `donutguide limit-mag`, run as a user runs them.

The quick report's numbers are checked against the paper's where they agree (Fig. 1's
error rate, Tables 1, 2 and 4 residuals within the paper's, the limiting SNR below the
paper's conservative 15, the full-to-new-moon difference of Fig. 9), and against what
the report says where they do not.
"""

from __future__ import annotations

import importlib.util
import math
import re
from dataclasses import replace

import numpy as np
import pytest

from donutguide.paper import ccd, original, table2
from donutguide.paper.limits import CASES, PAPER_AT_100S, Telescope, limiting_magnitude, snr
from donutguide.paper.seeing import PAPER as SEEING_PAPER
from donutguide.paper.table1 import PAPER as TABLE1_PAPER
from donutguide.paper.table2 import PAPER as TABLE2_PAPER
from donutguide.sim import Detector, Gaussian, Stars, random_stars, render
from tests.helpers import rendered_pair, run_cli

HAS_DONUTS = importlib.util.find_spec("donuts") is not None
PEER = original.LABEL


def test_the_snr_formula_by_hand():
    telescope = Telescope(sky=22.0)
    sigma = 2.5 / 2.3548
    inside = 1 - math.exp(-(2.5**2) / (2 * sigma**2))
    star = telescope.photons(20.0) * inside * 100
    sky = telescope.photons(22.0) * 0.25 * 100
    background = math.pi * 2.5**2 * (sky + 0.2 * 100 + 100)
    # Howell's CCD equation with the sky from as many pixels as the aperture: 1 + 1 = 2
    assert math.isclose(
        snr(telescope, 20.0, 100.0), star / math.sqrt(star + 2 * background), rel_tol=1e-5
    )
    known = replace(telescope, background_pixels=math.inf)
    assert math.isclose(snr(known, 20.0, 100.0), star / math.sqrt(star + background), rel_tol=1e-5)
    wide = replace(telescope, background_pixels=4 * math.pi * 2.5**2)
    assert math.isclose(
        snr(wide, 20.0, 100.0), star / math.sqrt(star + 1.25 * background), rel_tol=1e-5
    )
    for case in (telescope, known, wide):
        limit = limiting_magnitude(case, 100.0)
        assert math.isclose(snr(case, limit, 100.0), 15.0, rel_tol=1e-9)


def test_ccd_signal_for_inverts_snr():
    for target, pixels, background, n_b in ((15, 19.6, 300.0, None), (0.5, 3.0, 1.0, 7.0)):
        signal = ccd.signal_for(target, pixels, background, n_b)
        assert math.isclose(ccd.snr(signal, pixels, background, n_b), target, rel_tol=1e-12)
    assert math.isclose(ccd.aperture_fraction(2.5, 2.5), 1 - 2**-4)  # r = FWHM: 1 - 1/16


def test_limits_behave_as_physics_says():
    full, new = limiting_magnitude(Telescope(sky=18.0), 100), limiting_magnitude(Telescope(), 100)
    assert math.isclose(full, new)
    assert limiting_magnitude(Telescope(sky=22.0), 100) > full + 1.0  # darker sky, fainter stars
    assert limiting_magnitude(Telescope(), 1000) > limiting_magnitude(Telescope(), 100)
    noisy = Telescope(sky=22.0, read_noise=20.0)
    assert limiting_magnitude(noisy, 10) < limiting_magnitude(Telescope(sky=22.0), 10)


def test_original_settings_scale_with_the_frame():
    assert original.settings_for((2048, 2048)) == original.Settings(64, 32)
    assert original.settings_for((1027, 1056)) == original.Settings(64, 32)
    assert original.settings_for((50, 50)) == original.Settings(6, 2)


def test_original_reports_star_motion_not_the_correction():
    assert original.available() is HAS_DONUTS
    if not HAS_DONUTS:
        return  # nothing to measure; the report says the column is left out (tested below)
    reference, frame, _ = rendered_pair((3.4, -2.1), shape=(256, 256), n_stars=60)
    x, y = original.Original(reference).measure(frame)
    assert abs(x - 3.4) < 0.15 and abs(y + 2.1) < 0.15


def _section(report: str, title: str) -> str:
    start = report.index(f"## {title}")
    end = report.find("\n## ", start + 1)
    return report[start : end if end > 0 else None]


def _table(section: str) -> tuple[list[str], list[list[str]]]:
    lines = [line for line in section.splitlines() if line.startswith("|")]
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in lines]
    return cells[0], cells[2:]


def _column(header: list[str], rows: list[list[str]], name: str, label: str) -> float:
    row = next(r for r in rows if r[0] == label)
    return float(row[header.index(name)])


@pytest.fixture(scope="module")
def report(real, tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    result = run_cli("paper", "--quick", "--out", out, "--data", real)
    assert result.returncode == 0, result.stderr
    for name in ("fig1", "table1", "table2", "snr", "fig9", "table4", "fig10"):
        assert (out / f"{name}.png").stat().st_size > 5000
    return (out / "report.md").read_text()


@pytest.mark.realdata
def test_the_quick_report_has_every_test_and_its_run_time(report):
    for title in (
        "Fig. 1",
        "Table 1",
        "Table 2",
        "Section 3.5: limiting SNR",
        "Table 3 / Fig. 9",
        "Table 4",
        "Fig. 10",
    ):
        assert f"## {title}" in report, title
    assert re.search(r"Run: quick \(reduced trial counts\), \d+ s wall time", report)
    assert "guided 5x better than tracking passed" in report


@pytest.mark.realdata
def test_fig1_error_rate_as_low_as_the_papers(report):
    _, rows = _table(_section(report, "Fig. 1"))
    wrong = next(r for r in rows if r[0] == "wrong, integer peak")[2]
    assert float(re.search(r"\(([\d.]+) %\)", wrong).group(1)) <= 0.5  # paper: 0.07 %


@pytest.mark.realdata
def test_table1_and_table2_residuals_within_the_papers(report):
    header, rows = _table(_section(report, "Table 1"))
    worst_x = max(v[0] for v in TABLE1_PAPER.values())
    worst_y = max(v[1] for v in TABLE1_PAPER.values())
    # Not the Kepler FFI: +-40 px in its 120 px window is a third of it, and the full run
    # shows false accepts there (the report says so); the paper's frames were 1-2k px.
    for label in ("MicroObservatory", "NITES", "AuxTel"):
        assert _column(header, rows, "mean abs res x", label) <= worst_x, label
        assert _column(header, rows, "mean abs res y", label) <= worst_y, label
    header, rows = _table(_section(report, "Table 2"))
    worst_x = max(v[1] for v in TABLE2_PAPER.values())
    worst_y = max(v[2] for v in TABLE2_PAPER.values())
    for label in ("MicroObservatory", "NITES"):
        assert _column(header, rows, "mean abs res x", label) <= worst_x, label
        assert _column(header, rows, "mean abs res y", label) <= worst_y, label
    assert "residual within the paper's worst series (0.12 / 0.08 px) passed" in report


@pytest.mark.realdata
def test_table4_residuals_within_the_papers_at_every_seeing(report):
    header, rows = _table(_section(report, "Table 4"))
    ours = [r for r in rows if not r[0].startswith("paper")]
    assert len(ours) == len(SEEING_PAPER) == 9
    for row, (_, paper_x, paper_y) in zip(ours, SEEING_PAPER, strict=True):
        assert float(row[header.index("mean abs res x")]) <= paper_x
        assert float(row[header.index("mean abs res y")]) <= paper_y
        # with the original's border a bright star entering at the edge is not seen:
        # at most one frame in ten refused (without it, ~40 % are, the report says why)
        assert int(row[header.index("refused")]) <= 2
        assert int(row[header.index("refused")]) <= int(row[header.index("no border: refused")])
        assert float(row[header.index("no border: res y")]) <= paper_y


@pytest.mark.realdata
def test_limiting_snr_within_the_papers_conservative_15(report):
    section = _section(report, "Section 3.5")
    header, rows = _table(section)
    ours = float(rows[0][header.index("donutguide")])
    assert ours <= 15.0  # the paper's ~9 is not reached
    # what the bare method needs on the same stamps: ours may not cost much more
    assert ours <= float(rows[0][header.index("plain projections")]) + 2.0
    assert "SNR 15 (the paper's conservative limit) suffices passed" in section


@pytest.mark.realdata
def test_limiting_magnitudes_within_03_mag_of_the_papers(report):
    section = _section(report, "Table 3 / Fig. 9")
    header, rows = _table(section)
    for name, paper in PAPER_AT_100S.items():
        ours = _column(header, rows, "donutguide", f"V at 100 s, {name}")
        assert math.isclose(ours, limiting_magnitude(CASES[name], 100.0), abs_tol=1e-3)
        assert abs(ours - paper) <= 0.3
        assert f"{name} within 0.3 mag passed" in section
    difference = _column(header, rows, "donutguide", "new minus full moon at 100 s (mag)")
    assert abs(difference - 1.5) <= 0.3
    assert "new - full moon within 0.3 mag passed" in section
    assert "background known exactly (n_B infinite): 19.50 / 21.07" in section


@pytest.mark.realdata
def test_the_original_donuts_column_where_it_is_installed(report):
    sections = [
        _section(report, title) for title in ("Table 1", "Table 2", "Section 3.5", "Table 4")
    ]
    if not HAS_DONUTS:
        assert all(original.MISSING in section for section in sections)
        assert not any(PEER in name for section in sections for name in _table(section)[0])
        return
    for section in sections:
        assert any(PEER in name for name in _table(section)[0])
    header, rows = _table(sections[0])
    for label in ("MicroObservatory", "NITES"):  # a sign slip would leave 2x the shift
        assert _column(header, rows, f"{PEER} res x", label) < 0.2, label
        assert _column(header, rows, f"{PEER} res y", label) < 0.2, label
    header, rows = _table(sections[1])
    assert _column(header, rows, f"{PEER} res x", "NITES") < 0.05
    header, rows = _table(sections[2])
    assert 0.5 <= float(rows[0][header.index(PEER)]) <= 20.0


@pytest.mark.realdata
def test_the_column_is_left_out_saying_so_without_donuts(real, tmp_path, monkeypatch):
    (tmp_path / "real").mkdir()
    (tmp_path / "real" / "nites-donuts").symlink_to(real / "nites-donuts")
    monkeypatch.setattr(original, "available", lambda: False)
    section = table2.run(tmp_path, True, tmp_path / "real")
    assert not any(PEER in name for name in section.header)
    assert original.MISSING in section.notes
    nites = next(row for row in section.rows if row[0] == "NITES")
    assert len(nites) == len(section.header) and np.isfinite(nites[3])


def test_limit_mag_refuses_infinities_and_says_when_there_is_no_answer():
    bad = run_cli("limit-mag", "100", "--fwhm", "inf", "--read-noise", "inf")
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert "--fwhm must be a positive number, got inf" in bad.stderr
    assert "--read-noise must be zero or more, got inf" in bad.stderr
    huge = run_cli("limit-mag", "100", "--fwhm", "1e200")
    assert huge.returncode == 2 and "Traceback" not in huge.stderr
    assert "no limiting magnitude at 100 s" in huge.stderr


def test_limit_mag_command():
    result = run_cli("limit-mag", "100", "--sky", "22")
    assert result.returncode == 0 and "V =  20.73" in result.stdout
    known = run_cli("limit-mag", "100", "--sky", "22", "--background-pixels", "inf")
    assert known.returncode == 0 and "V =  21.07" in known.stdout
    small = run_cli("limit-mag", "10", "1000", "--radius", "1.25")
    assert small.returncode == 0 and len(small.stdout.splitlines()) == 3
    header, first, _ = small.stdout.splitlines()
    assert "V mag" in header and "SNR 15" in header
    assert first.startswith("    10.0 s  V = ") and first.endswith(" mag")
    bad = run_cli("limit-mag", "--efficiency", "2", "--dark", "-1", "--radius", "0", "--", "0")
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    for part in (
        "--efficiency must be in (0, 1], got 2.0",
        "--dark must be zero or more, got -1.0",
        "--radius must be a positive number, got 0.0",
        "exposure times must be positive seconds",
    ):
        assert part in bad.stderr, part


def test_field_turn_is_measured_on_every_stars_pixels():
    rng = np.random.default_rng(3)
    detector = Detector((300, 400))
    stars = random_stars(detector.shape, 200, rng, flux=(3e3, 1e5))
    first = render(detector, stars, Gaussian(2.5), rng)
    for degrees in (0.0, 0.2, -0.3):
        angle = math.radians(degrees)
        cx, cy = 199.5, 149.5  # the frame's centre: a turn about it and a (2, -1) px shift
        x, y = stars.x - cx, stars.y - cy
        turned = Stars(
            cx + 2 + x * math.cos(angle) - y * math.sin(angle),
            cy - 1 + x * math.sin(angle) + y * math.cos(angle),
            stars.flux,
        )
        last = render(detector, turned, Gaussian(2.5), rng)
        estimate = table2._rotation(first, last)
        assert abs(math.degrees(estimate) - degrees) <= 0.005, degrees
    assert math.isclose(table2._corner(0.01, (300, 400)), 0.01 * 250)


@pytest.mark.realdata
def test_table2_rigid_field_check_and_the_turning_field(report):
    section = _section(report, "Table 2")
    header, rows = _table(section)
    assert _column(header, rows, "at the corners (px)", "NITES") < table2.RIGID
    assert _column(header, rows, "at the corners (px)", "MicroObservatory") > table2.RIGID
    assert f"residual < 0.05 px where the field turned < {table2.RIGID} px" in section
    assert "passed" in section.split("residual < 0.05 px")[1][:60]
