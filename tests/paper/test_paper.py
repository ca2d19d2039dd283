"""`donutguide paper --quick` and `donutguide limit-mag`, run as a user runs them."""

from __future__ import annotations

import math

import pytest

from donutguide.paper.limits import Telescope, limiting_magnitude, snr
from tests.helpers import run_cli


def test_the_snr_formula_by_hand():
    telescope = Telescope(sky=22.0)
    sigma = 2.5 / 2.3548
    inside = 1 - math.exp(-(2.5**2) / (2 * sigma**2))
    star = telescope.photons(20.0) * inside * 100
    sky = telescope.photons(22.0) * 0.25 * 100
    expected = star / math.sqrt(star + math.pi * 2.5**2 * (sky + 0.2 * 100 + 100))
    assert math.isclose(snr(telescope, 20.0, 100.0), expected, rel_tol=1e-5)
    assert math.isclose(
        snr(telescope, limiting_magnitude(telescope, 100.0), 100.0), 15.0, rel_tol=1e-6
    )


def test_limits_behave_as_physics_says():
    full, new = limiting_magnitude(Telescope(sky=18.0), 100), limiting_magnitude(Telescope(), 100)
    assert math.isclose(full, new)
    assert limiting_magnitude(Telescope(sky=22.0), 100) > full + 1.0  # darker sky, fainter stars
    assert limiting_magnitude(Telescope(), 1000) > limiting_magnitude(Telescope(), 100)
    noisy = Telescope(sky=22.0, read_noise=20.0)
    assert limiting_magnitude(noisy, 10) < limiting_magnitude(Telescope(sky=22.0), 10)


@pytest.mark.realdata
def test_the_quick_report_has_every_test_side_by_side(real, tmp_path):
    result = run_cli("paper", "--quick", "--out", tmp_path, "--data", real)
    assert result.returncode == 0, result.stderr
    report = (tmp_path / "report.md").read_text()
    for title in (
        "Fig. 1",
        "Table 1",
        "Table 2",
        "limiting SNR",
        "Table 3 / Fig. 9",
        "Table 4",
        "Fig. 10",
    ):
        assert f"## {title}" in report or title in report
    for name in ("fig1", "table1", "table2", "snr", "fig9", "table4", "fig10"):
        assert (tmp_path / f"{name}.png").stat().st_size > 5000
    assert "| paper |" in report or "paper:" in report
    # the checks that hold: Fig. 1, Tables 1 and 2, Fig. 10
    for holds in (
        "wrong < 0.5 % passed",
        "mean residual < 0.2 px (paper's claim) passed",
        "residual < 0.05 px passed",
        "guided 5x better than tracking passed",
    ):
        assert holds in report, holds


def test_limit_mag_command():
    result = run_cli("limit-mag", "100", "--sky", "22")
    assert result.returncode == 0 and "V =  21.07" in result.stdout
    bad = run_cli("limit-mag", "100", "--efficiency", "2")
    assert bad.returncode == 2 and "--efficiency" in bad.stderr
