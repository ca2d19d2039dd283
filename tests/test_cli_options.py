"""Every command checks its options before any work: exit 2, one sentence, no traceback."""

from __future__ import annotations

import os
import shutil
import sqlite3

import pytest

from tests.helpers import run_cli


def _refused(result, *said: str) -> None:
    assert result.returncode == 2, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    for part in said:
        assert part in lines[0], lines[0]


@pytest.fixture
def night(data, tmp_path):
    folder = tmp_path / "night"
    folder.mkdir()
    for source in sorted(data.glob("J17490840-00*.fit.gz")):
        shutil.copy(source, folder / source.name)
    return folder


@pytest.mark.parametrize(
    ("options", "said"),
    [
        (["-o", "out.xlsx"], "--output out.xlsx: expected a file name ending in .ecsv, .csv or"),
        (["-o", "/missing/dir/out.ecsv"], "the folder /missing/dir does not exist"),
        (["--plot", "/missing/p.png"], "--plot /missing/p.png: the folder /missing does not"),
        (["--plot", "plot.pdf"], "--plot plot.pdf: expected a file name ending in .png"),
        (["--write-aligned", "/proc/x"], "--write-aligned /proc/x: the folder cannot be made"),
        (["--hdu", "5"], "--hdu 5: "),
        (["--jobs", "0"], "--jobs 0: expected a whole number of at least 1"),
        (["--jobs", "-2"], "--jobs -2: expected a whole number of at least 1"),
        (["--reference-stack", "0"], "--reference-stack 0: expected a whole number from 1 to 3"),
        (["--reference-stack", "-1"], "--reference-stack -1: expected a whole number from 1 to 3"),
        (["--reference-stack", "100"], "--reference-stack 100: expected a whole number from 1"),
        (["--scheduler", "local"], "--scheduler local: expected a Dask scheduler address"),
    ],
)
def test_align_refuses_a_bad_option_before_measuring(night, tmp_path, options, said):
    table = tmp_path / "shifts.ecsv"
    result = run_cli("align", night, "-o", table, *options)
    _refused(result, said)
    assert not table.exists()  # nothing was measured, nothing written
    if "--hdu" in options:
        assert "has no HDU 5; it has: 0 PRIMARY" in result.stderr


def test_align_of_a_folder_that_does_not_exist_writes_no_table(tmp_path):
    table = tmp_path / "shifts.ecsv"
    result = run_cli("align", tmp_path / "nothere", "-o", table)
    _refused(result, "no such file or folder:", "nothere")
    assert not table.exists()


def test_align_without_dask_names_the_extra_with_its_brackets(night, tmp_path):
    blocker = tmp_path / "nodask" / "dask"
    blocker.mkdir(parents=True)
    (blocker / "__init__.py").write_text("raise ImportError('dask is not installed here')\n")
    path = os.pathsep.join([str(blocker.parent), os.environ.get("PYTHONPATH", "")])
    result = run_cli(
        "align",
        night,
        "-o",
        tmp_path / "t.ecsv",
        "--scheduler",
        "tcp://127.0.0.1:1",
        PYTHONPATH=path,
    )
    _refused(result, "pip install 'donutguide[dask]'")


def test_demo_refuses_an_output_folder_it_cannot_make():
    _refused(run_cli("demo", "--out", "/proc/x", "--hours", "0.1"), "--out /proc/x/default")


def test_paper_refuses_a_missing_data_folder(tmp_path):
    result = run_cli("paper", "--quick", "--out", tmp_path / "paper", "--data", "/missing")
    _refused(result, "--data /missing does not exist; expected a folder")
    assert not (tmp_path / "paper" / "report.md").exists()


def test_log_export_refuses_a_file_that_is_not_a_log(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("not a log\n")
    _refused(run_cli("log", "export", text, "--phd2", tmp_path / "a.txt"), "is not a guide log")
    other = tmp_path / "other.sqlite"
    with sqlite3.connect(other) as connection:
        connection.execute("CREATE TABLE stars (name TEXT)")
    connection.close()
    result = run_cli("log", "export", other, "--phd2", tmp_path / "b.txt")
    _refused(result, "is an SQLite file but not a guide log")
    with sqlite3.connect(other) as connection:  # and the file was left as it was
        tables = {row[0] for row in connection.execute("SELECT name FROM sqlite_master")}
    connection.close()
    assert tables == {"stars"}


def test_log_export_refuses_a_missing_folder_and_a_negative_plate_scale(tmp_path):
    log = tmp_path / "guide.sqlite"
    with sqlite3.connect(log) as connection:
        connection.executescript("CREATE TABLE runs (id INTEGER); CREATE TABLE frames (id INTEGER)")
    connection.close()
    result = run_cli("log", "export", log, "--phd2", tmp_path / "missing" / "phd2.txt")
    _refused(result, "--phd2", "missing does not exist")
    result = run_cli("log", "export", log, "--phd2", tmp_path / "p.txt", "--plate-scale", "-1")
    _refused(result, "--plate-scale -1.0: expected a positive number of arcsec per pixel")


def test_measure_takes_a_folder_of_frames(night):
    result = run_cli("measure", night / "J17490840-001.fit.gz", f"{night}/", COLUMNS="200")
    assert result.returncode == 0, result.stderr
    assert "no such file" not in result.stdout
    for name in ("J17490840-001.fit.gz", "J17490840-002.fit.gz", "J17490840-003.fit.gz"):
        assert name in result.stdout
    assert "σx" in result.stdout and "σy" in result.stdout


def test_measure_table_keeps_file_names_whole_at_80_columns(night):
    result = run_cli("measure", night / "J17490840-001.fit.gz", night, COLUMNS="80")
    assert "J17490840-002.fit.gz" in result.stdout
    assert "+nan" not in result.stdout


def test_a_region_off_the_frame_is_said_as_a_fits_section(night):
    frames = [night / "J17490840-001.fit.gz", night / "J17490840-002.fit.gz"]
    result = run_cli("measure", *frames, "--region", "[2000:2100,1:100]")
    _refused(result, "region [2000:2100,1:100]", "1056×1027 frame")
    assert "slice(" not in result.stderr


def test_version_is_printed():
    from donutguide import __version__

    result = run_cli("--version")
    assert result.returncode == 0 and result.stdout.strip() == f"donutguide {__version__}"


def test_help_texts_keep_their_square_brackets():
    region = " ".join(run_cli("measure", "--help").stdout.split())  # lines joined again
    assert "as a FITS section '[x1:x2,y1:y2]' (1-based" in region
    radius = " ".join(run_cli("limit-mag", "--help").stdout.split())
    assert "aperture radius (px) [default: the FWHM]" in radius
