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
    "tests/guide/test_phd2_log.py",  # a simulated night of 1.4 hours, guided
    "tests/guide/replay/test_controller_nights.py",  # four real nights, three controllers each
    "tests/serve/test_gate_wire.py",  # `guide --simulate` served and dithered in real time
    "tests/serve/test_simulate_wire.py",  # the same, started anew for each client
    "tests/align/test_align_cli.py",
    "tests/align/test_align_comforts.py",
    "tests/align/test_cluster.py",
    "tests/align/test_turning_series.py",
    # single tests of 7 s or more in a run of the rest (2 cores, loaded)
    "tests/measure/test_fixed_pattern.py::test_a_small_motion_is_not_pulled_toward_zero",
    "tests/measure/test_fixed_pattern.py::test_the_uncertainty_of_a_faint_field_is_true",
    "tests/measure/test_fixed_pattern.py::test_a_faint_field_that_did_not_move_is_trusted",
    "tests/measure/test_fixed_pattern.py::test_the_2d_match_finds_a_faint_field",
    "tests/measure/test_fixed_pattern.py::test_another_faint_field_on_the_same_detector",
    "tests/measure/test_judge.py::test_a_real_frame_never_matches_its_own_transpose",
    "tests/measure/test_judge.py::test_a_small_frame_that_cannot_match_is_never_trusted",
    "tests/measure/test_judge.py::test_a_long_strip_of_another_field_is_never_trusted",
    "tests/measure/test_judge.py::test_a_turned_or_scaled_field_is_measured_or_refused",
    "tests/measure/test_robustness.py::test_another_sparse_field_is_never_trusted",
    "tests/measure/test_sparse_faint.py::test_a_sparse_faint_field_of_another_field_is_never",
    "tests/measure/test_judge.py::test_a_small_sparse_frame_of_another_field_is_never_trusted[128]",
    "tests/measure/test_real_frames.py::test_every_frame_of_the_turning_microobservatory",
    "tests/measure/test_real_frames.py::test_microobservatory_shifts_close_on_themselves",
    "tests/measure/test_real_frames.py::test_auxtel_donut_pairs_agree_with_each_other",
    "tests/measure/test_real_frames.py::test_auxtel_changed_donut_moves_as_its_light",
    "tests/measure/test_real_frames.py::test_m13_drift_is_found_despite_the_banding",
    "tests/measure/test_pixels.py::test_the_pixels_reach_the_photon_bound",
    "tests/measure/test_accuracy.py::test_uncertainty_tracks_the_scatter",
    "tests/align/test_aligned_fits.py::test_panoptes_aligned_frame_keeps_every_star",
    "tests/guide/test_control.py::test_a_second_a_frame_the_period_is_still_found",
    "tests/guide/test_control.py::test_a_steady_drift_below_the_deadband_is_held",
    "tests/sources/test_folder.py::test_pre_allocated_file_filled_in_slowly",
    # a simulated half-hour unguided, then the backlash measured on it
    "tests/guide/test_assist.py::test_the_assistant_finds_the_simulated_polar_error_periodic",
    "tests/test_config.py::test_config_check_on_a_bad_file_is_one_clear_message",
    "tests/test_config.py::test_config_init_then_check",
    "tests/test_config.py::test_config_init_refuses_to_overwrite",
    "tests/test_config_limits.py::test_config_check_refuses_a_watch_folder",
    "tests/test_cli.py::test_measure_shows_the_turn_of_a_field_that_turned",
    # the same command run again: quick keeps measure's pipe, terminal and --json runs and
    # replay's --json and bad-option runs
    "tests/test_cli.py::test_measure_prints_a_table_of_shifts",
    "tests/guide/replay/test_replay_cli.py::test_the_table_names_each_controller_and_the_night",
    "tests/guide/replay/test_replay_cli.py::test_bad_input_is_one_sentence_and_exit_2[args1-",
)
"""Test files, folders or tests (the start of their pytest ids) marked ``slow``:
``pytest -m "not slow"`` leaves them out (the quick subset of the README); CI runs
everything. Tests of real servers (``indi``,
``alpaca``) are slow too."""


def pytest_collection_modifyitems(config, items):
    for item in items:
        where = Path(str(item.path)).resolve().relative_to(ROOT).as_posix()
        test = f"{where}::{item.name}"
        named = any(test.startswith(prefix) for prefix in SLOW)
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
    # An expected failure is reported as skipped too; it ran, so it is not one.
    if report.skipped and not hasattr(report, "wasxfail"):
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
