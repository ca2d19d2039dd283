"""Section 3.5: the limiting SNR, one FWHM 2.5 px star on a 50x50 stamp."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from donutguide.paper import original
from donutguide.paper.plots import figure
from donutguide.paper.report import Section
from donutguide.reference import Reference
from donutguide.sim import Detector, Gaussian, Stars, render

__all__ = ["PAPER", "limit", "run"]

PAPER = 9.0  # "surpassed when the SNR ... reached SNR ~ 9"


def _flux_for(target: float, sky: float, read_noise: float) -> float:
    """Star electrons giving the paper's aperture SNR ``target`` on this sky."""
    inside = 1.0 - np.exp(-(2.5**2) / (2 * (2.5 / 2.3548) ** 2))
    pixels = np.pi * 2.5**2
    background = pixels * (sky + read_noise**2)
    signal = 0.5 * (target**2 + np.sqrt(target**4 + 4 * target**2 * background))
    return signal / inside


def limit(levels, rms, mean) -> float:
    """The first SNR at which rms and mean |residual| are both below 0.3 px (nan if none)."""
    below = [lv for lv, r, m in zip(levels, rms, mean, strict=True) if r < 0.3 and m < 0.3]
    return float(below[0]) if below else float("nan")


def _summary(errors: list) -> tuple[float, float]:
    errors = np.abs(np.nan_to_num(np.array(errors), nan=10.0))  # a failure counts as 10 px
    return float(np.sqrt(np.mean(errors**2))), float(np.mean(errors))


_DETECTOR = Detector((50, 50), gain=1.0, bias=100.0, read_noise=10.0)


def _curves(levels, shifts, peer: bool, rng) -> dict[str, list]:
    """(rms, mean) |residual| per SNR level, of donutguide and, if asked, the original."""
    detector, sky = _DETECTOR, 20.0
    curves = {"ours": [], "peer": []}
    for level in levels:
        flux = _flux_for(level, sky, detector.read_noise)
        star = Stars(np.array([24.5]), np.array([25.0]), np.array([flux]))
        clean = render(detector, star, Gaussian(2.5), rng, sky=sky, noise=False)
        reference = Reference(clean, max_shift=15)
        theirs = original.Original(clean) if peer else None
        ours, peers = [], []
        for dx, dy in shifts:
            frame = render(detector, star.moved(dx, dy), Gaussian(2.5), rng, sky=sky)
            shift = reference.measure(frame)
            ours.append((shift.x - dx, shift.y - dy))
            if theirs is not None:
                x, y = theirs.measure(frame)
                peers.append((x - dx, y - dy))
        curves["ours"].append(_summary(ours))
        if peer:
            curves["peer"].append(_summary(peers))
    return curves


def run(out: Path, quick: bool) -> Section:
    shifts_per_level = 20 if quick else 200
    levels = np.arange(0.5, 20.01, 0.5 if not quick else 1.0)
    peer = original.available()
    rng = np.random.default_rng(5)
    shifts = rng.uniform(-10, 10, (shifts_per_level, 2))
    curves = _curves(levels, shifts, peer, rng)
    found = limit(levels, *zip(*curves["ours"], strict=True))
    header = ("quantity", "paper", "donutguide")
    row = ("SNR where rms and mean residual drop below 0.3 px", "~9", found)
    notes = [
        "a 50-px projection sums 50 pixels of sky and read noise per element, so a "
        "projection method needs a higher aperture SNR than a centroid; our limit is higher "
        "than the paper's ~9 (the paper does not say how it set its stamps' SNR)"
    ]
    if peer:
        theirs = limit(levels, *zip(*curves["peer"], strict=True))
        header += (original.LABEL,)
        row += (theirs,)
        notes.append(
            f"{original.LABEL}: the same stamps and noise-free reference, "
            f"{original.settings_for(_DETECTOR.shape).describe()}; a wild answer counts as it is"
            + (
                "; it is a projection method too and gets there at a lower SNR than ours, so "
                "the projection alone does not explain our higher limit"
                if theirs < found
                else ""
            )
        )
    else:
        notes.append(original.MISSING)

    def draw(axes):
        lines = (("ours", "donutguide", "tab:blue"), ("peer", original.LABEL, "k"))
        for key, name, colour in lines:
            if curves[key]:
                values = np.array(curves[key])
                axes.semilogy(levels, values[:, 0], "o-", color=colour, label=f"{name} rms")
                axes.semilogy(levels, values[:, 1], "s--", color=colour, label=f"{name} mean")
        axes.axhline(0.3, color="k", ls=":")
        axes.set(xlabel="SNR (paper's definition)", ylabel="px", title="Limiting SNR")
        axes.legend(fontsize=8)

    return Section(
        "Section 3.5: limiting SNR",
        "One FWHM 2.5 px star rendered on a 50x50 stamp, read noise 10 e-, sky 20 e-/px, at "
        f"SNR 0.5-20 (aperture radius 2.5 px: S / sqrt(S + n_pix (sky + RN^2))); "
        f"{shifts_per_level} shifts within +-10 px at each SNR; a noise-free reference, as the "
        "paper's simulation implies.",
        header,
        [row],
        figure(out / "snr.png", draw),
        notes,
        {"SNR 15 (the paper's conservative limit) suffices": found <= 15},
    )
