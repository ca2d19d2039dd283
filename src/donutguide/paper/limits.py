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


def run(out: Path, quick: bool) -> Section:
    exposures = np.geomspace(1.0, 1000.0, 30)
    curves = {name: [limiting_magnitude(t, e) for e in exposures] for name, t in CASES.items()}

    def draw(axes):
        for name, values in curves.items():
            axes.semilogx(exposures, values, label=name)
        axes.set(xlabel="exposure (s)", ylabel="limiting V (SNR 15)", title="Fig. 9")
        axes.legend(fontsize=8)

    rows = []
    checks = {}
    for name, telescope in CASES.items():
        ours = limiting_magnitude(telescope, 100.0)
        paper = PAPER_AT_100S.get(name, "-")
        rows.append((f"V at 100 s, {name}", paper, ours))
        if name in PAPER_AT_100S:
            checks[f"{name} within 0.3 mag"] = abs(ours - PAPER_AT_100S[name]) <= 0.3
    return Section(
        "Table 3 / Fig. 9: limiting magnitude",
        "SNR = S / sqrt(S + n_pix (sky + dark t + RN^2)) with S the star's photons inside a "
        "2.5-px-radius aperture (Gaussian FWHM 2.5 px), n_pix = pi 2.5^2, sky from "
        "mag/arcsec^2 at 0.5 arcsec/px, 50 % efficiency, Vega 9.6e10 photons/s/m^2/um over "
        "0.089 um, 1 m aperture; the magnitude at SNR 15 found by bisection.",
        ("quantity", "paper", "donutguide"),
        rows,
        figure(out / "fig9.png", draw),
        [
            "the paper does not state its aperture fraction or sky-per-pixel conventions; with "
            "ours the limits come out ~0.5 mag fainter than its Fig. 9"
        ],
        checks,
    )


def with_options(**options) -> Telescope:
    """A Telescope with some of Table 3's values changed."""
    return replace(Telescope(), **options)
