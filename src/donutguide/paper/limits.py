"""Table 3 / Fig. 9: the faintest guide star (V) reaching SNR 15, against exposure time."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from donutguide.paper.plots import figure
from donutguide.paper.report import Section

__all__ = ["Telescope", "limiting_magnitude", "run", "snr"]


@dataclass(frozen=True)
class Telescope:
    """The paper's Table 3 (a 1 m telescope in V), as options."""

    aperture: float = 1.0  # m
    plate_scale: float = 0.5  # arcsec / px
    read_noise: float = 10.0  # e-
    dark: float = 0.2  # e- / s / px
    fwhm: float = 2.5  # px
    radius: float = 2.5  # px, photometric aperture
    efficiency: float = 0.5
    vega: float = 9.6e10  # photons / s / m2 / um
    width: float = 0.089  # um, V band
    sky: float = 18.0  # mag / arcsec2 (18 full moon, 22 new moon)
    target_snr: float = 15.0

    def photons(self, magnitude: float) -> float:
        """Photons per second detected from a source of this V magnitude."""
        area = math.pi * (self.aperture / 2.0) ** 2
        return self.vega * self.width * area * self.efficiency * 10 ** (-0.4 * magnitude)


def snr(telescope: Telescope, magnitude: float, exposure: float) -> float:
    """The paper's SNR: star in a radius-``radius`` aperture with sky, dark and read noise."""
    sigma = telescope.fwhm / (2.0 * math.sqrt(2.0 * math.log(2.0)))
    inside = 1.0 - math.exp(-(telescope.radius**2) / (2.0 * sigma**2))
    pixels = math.pi * telescope.radius**2
    star = telescope.photons(magnitude) * inside * exposure
    sky = telescope.photons(telescope.sky) * telescope.plate_scale**2 * exposure
    noise = star + pixels * (sky + telescope.dark * exposure + telescope.read_noise**2)
    return star / math.sqrt(noise)


def limiting_magnitude(telescope: Telescope, exposure: float) -> float:
    """The V magnitude at which ``snr`` equals the target, by bisection."""
    bright, faint = -5.0, 30.0
    for _ in range(60):
        middle = 0.5 * (bright + faint)
        if snr(telescope, middle, exposure) > telescope.target_snr:
            bright = middle
        else:
            faint = middle
    return 0.5 * (bright + faint)


CASES = {
    "full moon": Telescope(sky=18.0),
    "new moon": Telescope(sky=22.0),
    "new moon, +10 e- read noise": Telescope(sky=22.0, read_noise=20.0),
    "new moon, dark 1 e-/s/px": Telescope(sky=22.0, dark=1.0),
}
PAPER_AT_100S = {"full moon": 19.0, "new moon": 20.5}
_TWICE = 2.5 * math.log10(2.0)  # a sky twice as bright, in magnitudes


def variants() -> dict[str, tuple[float, float]]:
    """V at 100 s (full, new moon) under conventions the text leaves open; none is used.

    Each is a standard form of the CCD equation that Table 3 neither states nor rules out.
    """
    full, new = CASES["full moon"], CASES["new moon"]
    changes = {
        "all of the star's light inside the aperture": (
            replace(full, fwhm=1e-6),
            replace(new, fwhm=1e-6),
        ),
        "sky subtracted from an equal-area annulus (sky noise counted twice)": (
            replace(full, sky=full.sky - _TWICE),
            replace(new, sky=new.sky - _TWICE),
        ),
        "SNR 15 asked of the difference of two noisy frames (15 sqrt 2 each)": (
            replace(full, target_snr=15.0 * math.sqrt(2.0)),
            replace(new, target_snr=15.0 * math.sqrt(2.0)),
        ),
    }
    return {
        name: (limiting_magnitude(a, 100.0), limiting_magnitude(b, 100.0))
        for name, (a, b) in changes.items()
    }


def _notes(full: float, new: float) -> list[str]:
    gap_full, gap_new = full - PAPER_AT_100S["full moon"], new - PAPER_AT_100S["new moon"]
    scale = 10 ** (0.2 * (gap_full + gap_new))
    listed = "; ".join(f"{name}: {a:.2f} / {b:.2f}" for name, (a, b) in variants().items())
    return [
        "the paper's 19 and 20.5 are its text's 'V ~ 19 and 20.5' at 100 s, read off its "
        "Fig. 9; Table 3 fixes every input above, and its 'photometry aperture radius' makes "
        "the SNR that of the single star in an aperture (not of a projection), as here",
        f"ours are {gap_full:.2f} / {gap_new:.2f} mag fainter (full / new moon), nearly the "
        "same offset under a sky-dominated and a mixed sky + read-noise background, and the "
        "full-to-new difference agrees: the gap acts like a scale on the star's photon rate "
        f"(about {scale:.2f}x fewer photons than Table 3's Vega flux x width x area x "
        "efficiency) or, alike, a noise larger by a constant factor; the paper states "
        "neither, and extra sky noise alone would move the full-moon limit more than the "
        "new-moon one",
        f"variants the text leaves open (V at 100 s, full / new moon), not used: {listed}. "
        "Only the last lands within 0.3 mag, but the paper asks SNR 15 of the guide star in "
        "one frame, so using it would be tuning to match; our numbers are kept",
    ]


def run(out: Path, quick: bool) -> Section:
    exposures = np.geomspace(1.0, 1000.0, 30)
    curves = {name: [limiting_magnitude(t, e) for e in exposures] for name, t in CASES.items()}

    def draw(axes):
        for name, values in curves.items():
            axes.semilogx(exposures, values, label=name)
        axes.plot([100.0] * 2, list(PAPER_AT_100S.values()), "k*", ms=10, label="paper at 100 s")
        axes.set(xlabel="exposure (s)", ylabel="limiting V (SNR 15)", title="Fig. 9")
        axes.legend(fontsize=8)

    rows = []
    checks = {}
    ours = {name: limiting_magnitude(telescope, 100.0) for name, telescope in CASES.items()}
    for name, value in ours.items():
        paper = PAPER_AT_100S.get(name, "-")
        rows.append((f"V at 100 s, {name}", paper, value))
        if name in PAPER_AT_100S:
            checks[f"{name} within 0.3 mag"] = abs(value - PAPER_AT_100S[name]) <= 0.3
    difference = ours["new moon"] - ours["full moon"]
    rows.append(("new minus full moon at 100 s (mag)", 1.5, difference))
    checks["new - full moon within 0.3 mag"] = abs(difference - 1.5) <= 0.3
    return Section(
        "Table 3 / Fig. 9: limiting magnitude",
        "SNR = S / sqrt(S + n_pix (sky + dark t + RN^2)) with S the star's photons inside a "
        "2.5-px-radius aperture (Gaussian FWHM 2.5 px), n_pix = pi 2.5^2, sky from "
        "mag/arcsec^2 at 0.5 arcsec/px, 50 % efficiency, Vega 9.6e10 photons/s/m^2/um over "
        "0.089 um, 1 m aperture; the magnitude at SNR 15 found by bisection.",
        ("quantity", "paper", "donutguide"),
        rows,
        figure(out / "fig9.png", draw),
        _notes(ours["full moon"], ours["new moon"]),
        checks,
    )


def with_options(**options) -> Telescope:
    """A Telescope with some of Table 3's values changed."""
    return replace(Telescope(), **options)
