"""Every command's help: usage in capitals and examples that parse as written."""

from __future__ import annotations

import shlex

import pytest
import typer.main
from typer.testing import CliRunner

from donutguide.cli import app
from donutguide.commands.examples import EXAMPLES

ROOT = typer.main.get_command(app)


def _paths(command, prefix=()):
    yield prefix
    for name, sub in getattr(command, "commands", {}).items():
        yield from _paths(sub, (*prefix, name))


PATHS = list(_paths(ROOT))


def _command(path):
    command = ROOT
    for name in path:
        command = command.commands[name]
    return command


@pytest.mark.parametrize("path", PATHS, ids=lambda p: " ".join(p) or "donutguide")
def test_every_help_ends_with_examples_of_itself(path):
    result = CliRunner().invoke(app, [*path, "--help"], terminal_width=100)
    assert result.exit_code == 0, result.output
    usage = result.output.splitlines()[0]
    assert "{" not in usage and "}" not in usage, usage
    examples = result.output.split("Examples:")[1].splitlines()
    shown = [line.strip() for line in examples if line.strip()]
    assert shown, result.output
    for line in shown:
        assert line.startswith(" ".join(("donutguide", *path))), line


@pytest.mark.parametrize("path", [p for p in PATHS if p], ids=" ".join)
def test_every_example_parses_against_its_command(path):
    for line in EXAMPLES[" ".join(path)]:
        words = shlex.split(line.split("  #")[0].split(" > ")[0])
        assert words[: len(path) + 1] == ["donutguide", *path], line
        args = words[len(path) + 1 :]
        command = _command(path)
        if hasattr(command, "commands"):  # a group: its example is one of its commands'
            command, args = command.commands[args[0]], args[1:]
        if "--help" in args:
            continue
        with command.make_context(path[-1], list(args)) as context:  # raises if not valid
            assert context.params is not None


def test_usage_names_the_arguments_in_capitals():
    result = CliRunner().invoke(app, ["measure", "--help"], terminal_width=100)
    assert "measure [OPTIONS] REFERENCE FRAMES..." in result.output.splitlines()[0]
    result = CliRunner().invoke(app, ["config", "init", "--help"], terminal_width=100)
    assert "init [OPTIONS] [PATH]" in result.output.splitlines()[0]


def test_limit_mag_says_the_snr_it_reaches():
    result = CliRunner().invoke(app, ["limit-mag", "10", "--snr", "9"])
    assert result.exit_code == 0, result.output
    assert "reaching SNR 9 (--snr)" in result.output.splitlines()[0]
    help_text = " ".join(CliRunner().invoke(app, ["limit-mag", "--help"]).output.split())
    assert "signal-to-noise ratio --snr (15 unless given)" in help_text


def test_paper_prints_every_check_whole(monkeypatch, tmp_path):
    """The layer above the reproductions: their sections stand in (they take minutes)."""
    from donutguide.paper import run
    from donutguide.paper.report import Section

    long = "residual within the paper's worst series (0.12 / 0.08 px) at every one of the seeings"
    sections = [
        Section("Table 2", "", (), checks={long: True, "residual < 0.05 px at the corners": False})
    ]
    monkeypatch.setattr(run, "run_all", lambda *args, **kwargs: sections)
    data = tmp_path / "real"
    data.mkdir()
    result = CliRunner().invoke(
        app,
        ["paper", "--quick", "--out", str(tmp_path / "out"), "--data", str(data)],
        terminal_width=80,
    )
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert "Table 2: 1 of 2 checks as the paper" in lines
    assert f"  agrees: {long}" in lines
    assert "  DIFFERS: residual < 0.05 px at the corners" in lines
