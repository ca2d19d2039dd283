"""Which sub-pixel estimator: noise-free systematic error, PSF by PSF.

Run by hand: ``python benchmarks/bench_subpixel.py``. Stars are rendered
(pixel-integrated, never interpolated) at shifts stepping through a pixel, with
no noise, so what is left is the estimator's own bias. Rows: the three
estimators of donutguide (with and without the low-pass weight) and, where
installed, the original donuts and scikit-image's upsampled phase correlation.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import donuts_peer, skimage_peer, write_fits
from donutguide import Reference
from donutguide.sim import Detector, Donut, Gaussian, Moffat, random_stars, render

PSFS = {
    "FWHM 1.5": Gaussian(1.5),
    "FWHM 2.5": Gaussian(2.5),
    "FWHM 3": Gaussian(3.0),
    "FWHM 8": Gaussian(8.0),
    "Moffat 4": Moffat(4.0),
    "donut 40": Donut(40.0, softness=1.5),
}
FRACTIONS = np.linspace(0.0, 0.9, 10)


def main() -> None:
    detector = Detector((512, 512), dtype=np.float64, full_well=1e12)
    methods = {
        "fourier + low-pass (default)": {},
        "fourier, no low-pass": {"lowpass": None},
        "3-point parabola": {"estimator": "parabola"},
        "3-point gaussian": {"estimator": "gaussian"},
    }
    header = f"{'max |error| (px), noise-free':32s}" + "".join(f"{n:>10s}" for n in PSFS)
    print(header)
    rows = {name: [] for name in [*methods, "donuts 0.4.0", "skimage pcc x100"]}
    donuts, skimage = donuts_peer(), skimage_peer()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for psf_name, psf in PSFS.items():
            rng = np.random.default_rng(7)
            n = 25 if "donut" in psf_name else 60
            stars = random_stars(detector.shape, n, rng, flux=(1e4, 1e6), margin=psf.radius + 12)
            reference = render(detector, stars, psf, rng, noise=False)
            frames = [
                render(detector, stars.moved(3 + f, -5 - f), psf, rng, noise=False)
                for f in FRACTIONS
            ]
            truth = [(3 + f, -5 - f) for f in FRACTIONS]
            for name, options in methods.items():
                ours = Reference(reference, **options)
                errors = [
                    max(abs(s.x - tx), abs(s.y - ty))
                    for s, (tx, ty) in zip(map(ours.measure, frames), truth, strict=True)
                ]
                rows[name].append(max(errors))
            if donuts is not None:
                peer = donuts(write_fits(folder / "r.fits", reference.astype(np.float32)))
                errors = []
                for k, (frame, (tx, ty)) in enumerate(zip(frames, truth, strict=True)):
                    x, y = peer.measure(write_fits(folder / f"f{k}.fits", frame.astype(np.float32)))
                    errors.append(max(abs(x - tx), abs(y - ty)))
                rows["donuts 0.4.0"].append(max(errors))
            if skimage is not None:
                errors = []
                for frame, (tx, ty) in zip(frames, truth, strict=True):
                    x, y = skimage(reference, frame)
                    errors.append(max(abs(x - tx), abs(y - ty)))
                rows["skimage pcc x100"].append(max(errors))
    for name, values in rows.items():
        if values:
            print(f"{name:32s}" + "".join(f"{v:10.4f}" for v in values))


if __name__ == "__main__":
    main()
