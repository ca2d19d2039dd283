"""An example for every command, shown at the end of its ``--help``.

Each line is a command line a user can type as it stands (a test parses every one against
its command's options); the comment after ``#`` says what it does.
"""

from __future__ import annotations

__all__ = ["EXAMPLES", "epilog"]

EXAMPLES: dict[str, tuple[str, ...]] = {
    "": (
        "donutguide demo  # a simulated night of guiding, in a few minutes",
        "donutguide measure --help  # and so for every command",
    ),
    "measure": (
        "donutguide measure night/frame-001.fits night/  # every frame of the folder",
        "donutguide measure ref.fits 'night/*.fits' --json > shifts.json",
        "donutguide measure ref.fits frame.fits --refine projections --border 20",
    ),
    "demo": (
        "donutguide demo  # a simulated night, unguided then guided",
        "donutguide demo --night nites --hours 1 --compare-pid",
    ),
    "guide": (
        "donutguide guide --simulate  # no hardware: try it all",
        "donutguide guide --config observatory.toml --watch /data/tonight",
        "donutguide guide --config observatory.toml --camera indi:'CCD Simulator'@localhost:7624",
    ),
    "assist": (
        "donutguide assist --simulate --minutes 20 --apply --config observatory.toml",
        "donutguide assist PHD2_GuideLog_2026-12-24_201500.txt --json",
    ),
    "replay": (
        "donutguide replay PHD2_GuideLog_2017-02-07_190949.txt  # every controller on it",
        "donutguide replay PHD2_GuideLog_2017-02-07_190949.txt --backlash-dec 500 --json",
    ),
    "calibrate": (
        "donutguide calibrate --config observatory.toml --watch /data/tonight --steps 8",
    ),
    "align": (
        "donutguide align 'night/*.fits' -o shifts.ecsv --plot shifts.png",
        "donutguide align night/ --reference-stack 5 --write-aligned aligned/ --jobs 2",
    ),
    "paper": ("donutguide paper --quick --out runs/paper",),
    "limit-mag": (
        "donutguide limit-mag 1 10 60  # the paper's 1 m telescope, SNR 15",
        "donutguide limit-mag 2 5 --aperture 0.2 --plate-scale 1.2 --snr 10",
    ),
    "monitor": ("donutguide monitor runs/simulate --plate-scale 1.5  # http://127.0.0.1:8400/",),
    "log": ("donutguide log export runs/simulate/guide.sqlite --phd2 PHD2_GuideLog.txt",),
    "log export": ("donutguide log export runs/simulate/guide.sqlite --phd2 PHD2_GuideLog.txt",),
    "config": ("donutguide config init observatory.toml",),
    "config init": ("donutguide config init observatory.toml --force",),
    "config check": ("donutguide config check observatory.toml",),
}


def epilog(path: str) -> str | None:
    """The help's closing paragraph for the command ``path`` ("config init"), or None."""
    lines = EXAMPLES.get(path)
    if not lines:
        return None
    # \b keeps the lines as written (the help's text is otherwise re-wrapped)
    return "Examples:\n\n\b\n" + "\n".join(f"  {line}" for line in lines)
