"""Fig. 10: the NITES on-sky test, in simulation: tracking alone and guided."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from donutguide.night import NIGHTS, simulate_night
from donutguide.paper.plots import figure
from donutguide.paper.report import Section

__all__ = ["run"]


def run(out: Path, quick: bool) -> Section:
    night = NIGHTS["nites"]
    unguided = simulate_night(
        replace(night, hours=2.0 if quick else 3.5), out / "fig10", runs=("unguided",)
    )
    guided = simulate_night(
        replace(night, hours=2.0 if quick else 4.3), out / "fig10", runs=("guided",)
    )
    summary = {**unguided.summary(), **guided.summary()}

    def draw(axes):
        for result, run, marker, colour in (
            (unguided, "unguided", ".", "tab:red"),
            (guided, "guided", "+", "tab:blue"),
        ):
            xy = result.positions[run]
            axes.plot(xy[:, 0], xy[:, 1], marker, color=colour, ms=4, label=run)
        axes.set(
            xlabel="x (px)",
            ylabel="y (px)",
            aspect="equal",
            title="Fig. 10: NITES-like mount, tracking and guided",
        )
        axes.legend(fontsize=8)

    rows = [
        ("hours", "3.5 / 4.3", f"{unguided.night.hours} / {guided.night.hours}"),
        ("rms, tracking only (px)", "several px (drift + PE)", summary["unguided_rms_px"]),
        ("rms, guided (px)", "~1-2 px (PE faster than the cadence)", summary["guided_rms_px"]),
        ("p-p x, guided (px)", "-", summary["guided_ptp_x_px"]),
    ]
    return Section(
        "Fig. 10: on-sky test, simulated",
        "A NITES-like mount (periodic error +-6 px, 4-minute period, polar drift), 30 s "
        "frames; positions relative to the first frame, tracking alone and guided "
        "(donutguide's predictive control).",
        ("quantity", "paper", "donutguide"),
        rows,
        figure(out / "fig10.png", draw, size=(6, 6)),
        [
            "the paper's figure is a drawing without numbers; our guided rms is the measured "
            "star motion, frame to frame"
        ],
        {
            "guided rms < 1 px": summary["guided_rms_px"] < 1.0,
            "guided 5x better than tracking": summary["unguided_rms_px"]
            > 5 * summary["guided_rms_px"],
        },
    )
