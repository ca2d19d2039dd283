"""Tables that never cut a number: at 80 columns on a terminal, and as plain rows in a pipe."""

from __future__ import annotations

import io
import os
import pty
import re
import shutil
import subprocess
import sys

from rich.console import Console

from donutguide.commands.tables import Column, print_table

COLUMNS = [
    Column("file", text=True, right=False),
    Column("x"),
    Column("σx", drop=2),
    Column("y"),
    Column("σy", drop=2),
    Column("turn (°)", drop=3),
    Column("scale", drop=4),
    Column("ok", right=False),
    Column("reason", text=True, right=False, drop=1),
]
REASON = "x: no clear peak; significance 1.0 against the 5.0 asked (--min-significance)"
ROWS = [
    (f"night-of-2026-12-24/frame-{i:04d}.fits", f"{-2.12345 * i:+.3f}", "0.012",
     f"{4.6789 * i:+.3f}", "0.016", f"{-0.5714 * i:+.4f}", "1.00003", "yes" if i % 2 else "no",
     "" if i % 2 else REASON)
    for i in range(1, 7)
]  # fmt: skip
BOX = set("┏┃━┡│└┘┓┩╇┳┻┴")


def _drawn(width: int) -> str:
    stream = io.StringIO()
    console = Console(file=stream, width=width, force_terminal=True, color_system=None)
    print_table(COLUMNS, ROWS, title="Star motion", caption="files in /data", console=console)
    return stream.getvalue()


def _numbers(text: str) -> list[str]:
    return re.findall(r"[+-]?\d+\.\d+", text)


def test_at_80_columns_no_line_is_wider_and_no_number_is_cut():
    text = _drawn(80)
    assert max(len(line) for line in text.splitlines()) <= 80
    assert "…" not in text
    shown = _numbers(text)
    for row in ROWS:
        for cell in (row[1], row[3]):  # x and y are never left out
            assert cell in shown, (cell, text)
    for number in shown:  # whatever is shown is a whole cell
        assert any(number in row for row in ROWS) or number in REASON, number


def test_a_narrow_terminal_leaves_columns_out_and_says_which():
    text = _drawn(50)
    assert max(len(line) for line in text.splitlines()) <= 50
    assert "σx" not in text.split("files in /data")[0]  # the heading is gone, named below
    flat = " ".join(text.split())
    assert "left out to fit 50 columns (see --json)" in flat
    assert "σx, σy" in flat
    for row in ROWS:
        assert row[1] in _numbers(text) and row[3] in _numbers(text)


def test_a_pipe_gets_plain_rows_with_every_column_whole():
    stream = io.StringIO()
    console = Console(file=stream, width=80)  # not a terminal
    print_table(COLUMNS, ROWS, title="Star motion", console=console)
    lines = stream.getvalue().splitlines()
    assert lines[0] == "# Star motion"
    assert lines[1].split()[:3] == ["file", "x", "σx"]
    assert not BOX & set(stream.getvalue())
    for row, line in zip(ROWS, lines[2:], strict=True):
        assert line.split()[:8] == list(row[:8])  # one line a row, awk-ready
        assert line.endswith(row[8])  # the reason whole, however long the line


def _measure(data, tmp_path, *, terminal: bool) -> str:
    bad = tmp_path / "a-file-whose-name-says-it-is-not-a-frame-at-all.fits"
    bad.write_bytes(b"not a fits file" * 100)
    frames = []
    for i in (1, 2, 3):
        frames.append(str(tmp_path / f"J17490840-00{i}.fit.gz"))
        shutil.copy(data / f"J17490840-00{i}.fit.gz", frames[-1])
    command = [sys.executable, "-m", "donutguide.cli", "measure", *frames, str(bad)]
    env = {**os.environ, "COLUMNS": "80", "TERM": "dumb"}
    if not terminal:
        done = subprocess.run(command, capture_output=True, text=True, env=env)
        return done.stdout
    leader, follower = pty.openpty()
    with subprocess.Popen(command, stdout=follower, stderr=subprocess.DEVNULL, env=env) as run:
        os.close(follower)
        chunks = []
        while True:
            try:
                chunk = os.read(leader, 4096)
            except OSError:  # the command ended: the terminal closed
                break
            if not chunk:
                break
            chunks.append(chunk)
        run.wait()
    os.close(leader)
    return b"".join(chunks).decode("utf-8", "replace")


def test_measure_on_an_80_column_terminal(data, tmp_path):
    text = re.sub(r"\x1b\[[0-9;]*m", "", _measure(data, tmp_path, terminal=True))
    assert "┃" in text and "…" not in text
    assert max(len(line) for line in text.splitlines()) <= 80
    row = next(line for line in text.splitlines() if "J17490840-002.fit.gz" in line)
    x, y = (float(v) for v in _numbers(row)[::2])
    assert abs(x - 0.90) < 0.15 and abs(y + 2.32) < 0.15  # both numbers whole (NITES 002)


def test_measure_in_a_pipe(data, tmp_path):
    text = _measure(data, tmp_path, terminal=False)
    assert not BOX & set(text)
    row = next(line for line in text.splitlines() if line.startswith("J17490840-002"))
    assert len(_numbers(row)) == 4  # x, σx, y, σy whole on the file's own line
    bad = next(line for line in text.splitlines() if line.startswith("a-file-whose-name"))
    assert "expected a FITS file with an image" in bad  # the reason whole on its line
