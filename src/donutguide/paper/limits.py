"""Table 3 / Fig. 9: the faintest guide star (V) reaching SNR 15, against exposure time."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from donutguide.paper import ccd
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
    background_pixels: float | None = None  # n_B; None: as many as the aperture

    def photons(self, magnitude: float) -> float:
        """Photons per second detected from a source of this V magnitude."""
        area = math.pi * (self.aperture / 2.0) ** 2
        return self.vega * self.width * area * self.efficiency * 10 ** (-0.4 * magnitude)

    @property
    def pixels(self) -> float:
        """Pixels in the photometric aperture."""
        return math.pi * self.radius**2

    def background(self, exposure: float) -> float:
        """Sky + dark electrons + read-noise variance of one pixel in one exposure."""
        sky = self.photons(self.sky) * self.plate_scale**2
        return (sky + self.dark) * exposure + self.read_noise**2

    def star(self, magnitude: float, exposure: float) -> float:
        """Electrons of a star of this V magnitude inside the aperture."""
        return self.photons(magnitude) * ccd.aperture_fraction(self.fwhm, self.radius) * exposure


def snr(telescope: Telescope, magnitude: float, exposure: float) -> float:
    """The CCD equation's SNR of one star of this magnitude (see `donutguide.paper.ccd`)."""
    return ccd.snr(
        telescope.star(magnitude, exposure),
        telescope.pixels,
        telescope.background(exposure),
        telescope.background_pixels,
    )


def limiting_magnitude(telescope: Telescope, exposure: float) -> float:
    """The V magnitude at which `snr` equals the telescope's target SNR."""
    needed = ccd.signal_for(
        telescope.target_snr,
        telescope.pixels,
        telescope.background(exposure),
        telescope.background_pixels,
    )
    return -2.5 * math.log10(needed / telescope.star(0.0, exposure))


CASES = {
    "full moon": Telescope(sky=18.0),
    "new moon": Telescope(sky=22.0),
    "new moon, +10 e- read noise": Telescope(sky=22.0, read_noise=20.0),
    "new moon, dark 1 e-/s/px": Telescope(sky=22.0, dark=1.0),
}
PAPER_AT_100S = {"full moon": 19.0, "new moon": 20.5}


def variants() -> dict[str, tuple[float, float]]:
    """V at 100 s (full, new moon) under other readings of Table 3; none is used."""
    full, new = CASES["full moon"], CASES["new moon"]
    changes = {
        "background known exactly (n_B infinite)": {"background_pixels": math.inf},
        "all of the star's light inside the aperture": {"fwhm": 1e-6},
    }
    return {
        name: (
            limiting_magnitude(replace(full, **change), 100.0),
            limiting_magnitude(replace(new, **change), 100.0),
        )
        for name, change in changes.items()
    }


def _notes() -> list[str]:
    found = variants()
    listed = "; ".join(f"{name}: {a:.2f} / {b:.2f}" for name, (a, b) in found.items())
    known = found["background known exactly (n_B infinite)"]
    above = (known[0] - PAPER_AT_100S["full moon"], known[1] - PAPER_AT_100S["new moon"])
    return [
        "the paper's 19 and 20.5 are its text's 'V ~ 19 and 20.5' at 100 s, read off its "
        "Fig. 9; Table 3 fixes every input but the background's own noise, which the paper "
        "does not state: we assume the CCD equation of Howell's handbook (which the paper "
        "cites) with the background estimated from as many pixels as the aperture holds; the "
        "limiting-SNR test uses the same definition",
        f"other readings (V at 100 s, full / new moon), not used: {listed}; with a perfectly "
        f"known background the limits would be {above[0]:.2f} / {above[1]:.2f} mag fainter "
        "than the paper's",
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
        "SNR = S / sqrt(S + n_pix (1 + n_pix/n_B) (sky + dark t + RN^2)) (Howell's CCD "
        "equation, n_B = n_pix) with S the star's photons inside a 2.5-px-radius aperture "
        "(Gaussian FWHM 2.5 px), n_pix = pi 2.5^2, sky from mag/arcsec^2 at 0.5 arcsec/px, "
        "50 % efficiency, Vega 9.6e10 photons/s/m^2/um over 0.089 um, 1 m aperture; the "
        "magnitude at SNR 15 solved exactly.",
        ("quantity", "paper", "donutguide"),
        rows,
        figure(out / "fig9.png", draw),
        _notes(),
        checks,
    )


def with_options(**options) -> Telescope:
    """A Telescope with some of Table 3's values changed."""
    return replace(Telescope(), **options)
