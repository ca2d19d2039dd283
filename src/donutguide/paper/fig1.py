"""Fig. 1 / section 2: a defocused 1-D projection, scaled and with pixel noise."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from donutguide.measure import profile_shift
from donutguide.paper.plots import figure
from donutguide.paper.report import Section

__all__ = ["run"]


def _profile(length: int = 40, centre: float = 20.0) -> np.ndarray:
    """A slightly defocused star collapsed to 1-D: two peaks either side of centre."""
    x = np.arange(length)
    return sum(np.exp(-0.5 * ((x - centre - d) / 2.0) ** 2) for d in (-3.0, 3.0))


def run(out: Path, quick: bool) -> Section:
    trials = 1000 if quick else 10000
    rng = np.random.default_rng(1)
    wrong_integer = wrong_subpixel = 0
    errors = []
    for _ in range(trials):
        shift = int(rng.integers(-8, 9))
        reference = _profile()
        frame = _profile(centre=20.0 + shift) * rng.uniform(0.5, 2.0)
        frame = frame * (1.0 + 0.1 * rng.standard_normal(frame.size))  # +-20 % at 2 sigma
        integer, sub = profile_shift(reference, frame, max_shift=15)
        wrong_integer += integer != shift
        wrong_subpixel += abs(sub - shift) >= 0.5
        errors.append(sub - shift)
    rms = float(np.sqrt(np.mean(np.square(errors))))

    def draw(axes):
        x = np.arange(40)
        axes.plot(x, _profile(), "r-", label="reference")
        example = _profile(centre=24.0) * 1.4 * (1 + 0.2 * rng.standard_normal(40))
        axes.plot(x, example, "b.-", label="comparison (+4 px, x1.4, 20 % noise)")
        axes.set(xlabel="pixel", ylabel="projection", title="Fig. 1: a defocused projection")
        axes.legend(fontsize=8)

    section = Section(
        "Fig. 1 / section 2: 1-D simulation",
        "A double-peaked 40-px projection is shifted by a random whole number of pixels, "
        "scaled by 0.5-2 and given Gaussian noise of +-20 % (2 sigma) per pixel, then "
        f"measured back {trials} times; an answer is wrong when it misses the shift by half "
        "a pixel or more.",
        ("quantity", "paper", "donutguide"),
        [
            ("trials", 10000, trials),
            (
                "wrong, integer peak",
                "7 (0.07 %)",
                f"{wrong_integer} ({100 * wrong_integer / trials:.2f} %)",
            ),
            (
                "wrong, sub-pixel peak",
                "-",
                f"{wrong_subpixel} ({100 * wrong_subpixel / trials:.2f} %)",
            ),
            ("rms error of the sub-pixel shift (px)", "-", rms),
        ],
        figure(out / "fig1.png", draw),
        ["the paper's exact noise and scaling are not given; ours are stated above"],
        {"wrong < 0.5 %": wrong_integer < 0.005 * trials},
    )
    return section
