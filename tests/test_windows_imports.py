"""donutguide imports, and its command line answers, where Unix-only modules do not exist.

Windows (where N.I.N.A., SGP, APT, ACP and MaxIm run) has no ``fcntl``, ``termios``,
``resource``, ``pwd`` or ``grp``, no ``SIGHUP`` or ``SIGALRM``, no ``os.fork`` and no
socket files. A fresh interpreter is started with all of them made unavailable, then
imports every module of the package and prints every command's help.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import donutguide

UNIX_ONLY = ("fcntl", "termios", "resource", "pwd", "grp", "tty", "pty", "syslog", "posix_ipc")

_SOURCE = str(Path(donutguide.__file__).parent)

_WITHOUT_UNIX = f"""
import importlib, os, pkgutil, signal, socket, sys

# The libraries donutguide stands on take their own Unix paths here (sys.platform says
# linux) and their Windows paths there: they are imported first, and only an import
# statement in donutguide's own code is refused (even of a module already loaded).
import builtins
import numpy, scipy.fft, scipy.ndimage, scipy.optimize, scipy.signal, astropy.io.fits
import matplotlib, matplotlib.pyplot, typer, click, rich.console, watchfiles, sqlite3
import alpaca.telescope

loaded = builtins.__import__

def not_on_windows(name, globals=None, locals=None, fromlist=(), level=0):
    ours = str((globals or {{}}).get("__name__", "")).startswith("donutguide")
    if ours and level == 0 and name.split(".")[0] in {UNIX_ONLY!r}:
        raise ModuleNotFoundError(f"No module named {{name!r}} (as on Windows)", name=name)
    return loaded(name, globals, locals, fromlist, level)

builtins.__import__ = not_on_windows
for name in ("SIGHUP", "SIGQUIT", "SIGUSR1", "SIGUSR2", "SIGALRM", "SIGPIPE", "SIGCHLD",
             "SIGTSTP", "SIGCONT", "SIGWINCH", "SIGKILL"):
    if hasattr(signal, name):
        delattr(signal, name)
for name in ("fork", "forkpty", "getuid", "geteuid", "getpgid", "killpg", "setsid",
             "getloadavg", "statvfs", "O_NONBLOCK"):
    if hasattr(os, name):
        delattr(os, name)
if hasattr(socket, "AF_UNIX"):
    delattr(socket, "AF_UNIX")

import donutguide
names = [m.name for m in pkgutil.walk_packages(donutguide.__path__, "donutguide.")]
for name in names:
    importlib.import_module(name)
print("imported", len(names))

import click, typer.main
from typer.testing import CliRunner
from donutguide.cli import app

def paths(command, prefix):
    yield prefix
    for name, sub in getattr(command, "commands", {{}}).items():
        yield from paths(sub, [*prefix, name])

runner = CliRunner()
for args in paths(typer.main.get_command(app), []):
    result = runner.invoke(app, [*args, "--help"])
    if result.exit_code != 0:
        raise SystemExit(f"{{args}} --help: exit {{result.exit_code}}: {{result.output}}"
                         f"{{result.exception!r}}")
    print("help", " ".join(args) or "(top)")
"""


def test_every_module_and_every_help_without_unix_only_modules():
    source = str(Path(_SOURCE).parent)
    env = {**os.environ, "PYTHONPATH": source + os.pathsep + os.environ.get("PYTHONPATH", "")}
    done = subprocess.run(
        [sys.executable, "-c", _WITHOUT_UNIX], capture_output=True, text=True, env=env
    )
    assert done.returncode == 0, done.stderr[-3000:] + done.stdout[-1000:]
    lines = done.stdout.splitlines()
    imported = int(lines[0].split()[1])
    assert imported > 100  # every module, not an empty walk
    helped = {line.removeprefix("help ") for line in lines[1:]}
    for command in ("(top)", "measure", "guide", "demo", "align", "monitor", "config init"):
        assert command in helped, sorted(helped)


def test_the_finder_really_hides_a_unix_only_module():
    """The check above would pass vacuously if the hiding did not work."""
    probe = _WITHOUT_UNIX.split("import donutguide")[0]
    probe += "exec('import fcntl', {'__name__': 'donutguide.probe'})\n"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode != 0 and "No module named 'fcntl' (as on Windows)" in done.stderr
