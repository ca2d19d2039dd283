"""Section 3.5: the limiting SNR, one FWHM 2.5 px star on a 50x50 stamp."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from donutguide.paper.plots import figure
from donutguide.paper.report import Section
from donutguide.reference import Reference
from donutguide.sim import Detector, Gaussian, Stars, render

__all__ = ["run"]


def _flux_for(target: float, sky: float, read_noise: float) -> float:
    """Star electrons giving the paper's aperture SNR ``target`` on this sky."""
    inside = 1.0 - np.exp(-(2.5**2) / (2 * (2.5 / 2.3548) ** 2))
    pixels = np.pi * 2.5**2
    background = pixels * (sky + read_noise**2)
    signal = 0.5 * (target**2 + np.sqrt(target**4 + 4 * target**2 * background))
    return signal / inside


def run(out: Path, quick: bool) -> Section:
    shifts_per_level = 20 if quick else 200
    levels = np.arange(0.5, 20.01, 0.5 if not quick else 1.0)
    rng = np.random.default_rng(5)
    detector = Detector((50, 50), gain=1.0, bias=100.0, read_noise=10.0)
    sky = 20.0
    shifts = rng.uniform(-10, 10, (shifts_per_level, 2))
    rms, mean = [], []
    for level in levels:
        flux = _flux_for(level, sky, detector.read_noise)
        star = Stars(np.array([24.5]), np.array([25.0]), np.array([flux]))
        errors = []
        reference = Reference(
            render(detector, star, Gaussian(2.5), rng, sky=sky, noise=False), max_shift=15
        )
        for dx, dy in shifts:
            frame = render(detector, star.moved(dx, dy), Gaussian(2.5), rng, sky=sky)
            shift = reference.measure(frame)
            errors.append((shift.x - dx, shift.y - dy))
        errors = np.abs(np.nan_to_num(np.array(errors), nan=10.0))  # a failure counts as 10 px
        rms.append(float(np.sqrt(np.mean(errors**2))))
        mean.append(float(np.mean(errors)))
    below = [lv for lv, r, m in zip(levels, rms, mean, strict=True) if r < 0.3 and m < 0.3]
    limit = float(below[0]) if below else float("nan")

    def draw(axes):
        axes.semilogy(levels, rms, "o-", label="rms residual")
        axes.semilogy(levels, mean, "s-", label="mean |residual|")
        axes.axhline(0.3, color="k", ls=":")
        axes.set(xlabel="SNR (paper's definition)", ylabel="px", title="Limiting SNR")
        axes.legend(fontsize=8)

    return Section(
        "Section 3.5: limiting SNR",
        "One FWHM 2.5 px star rendered on a 50x50 stamp, read noise 10 e-, sky 20 e-/px, at "
        f"SNR 0.5-20 (aperture radius 2.5 px: S / sqrt(S + n_pix (sky + RN^2))); "
        f"{shifts_per_level} shifts within +-10 px at each SNR; a noise-free reference, as the "
        "paper's simulation implies.",
        ("quantity", "paper", "donutguide"),
        [("SNR where rms and mean residual drop below 0.3 px", "~9", limit)],
        figure(out / "snr.png", draw),
        [
            "a 50-px projection sums 50 pixels of sky and read noise per element, so a "
            "projection method needs a higher aperture SNR than a centroid; our limit is higher "
            "than the paper's ~9"
        ],
        {"limit below 15 (the paper's conservative SNR)": limit < 15},
    )
