"""Aligned FITS a pipeline can trust: checksums, WCS moved with the pixels, NaN outside."""

from __future__ import annotations

import re
import subprocess
import sys
import warnings

import numpy as np
import pytest
from astropy.coordinates import SkyCoord
from astropy.io import fits
from astropy.wcs import WCS

from donutguide import Reference
from donutguide.align.motion import Similarity
from donutguide.align.output import aligned_hdu, aligned_pixels, write_aligned
from donutguide.align.run import Row
from donutguide.frames import Frame
from donutguide.io import read_frame
from donutguide.sim.field import Stars, star_electrons
from donutguide.sim.psf import Gaussian


def _open_checked(path):
    """Read a FITS file verifying its checksums; any warning fails."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with fits.open(path, checksum=True) as hdus:
            return hdus[0].data.astype(float), hdus[0].header.copy()


def _separation_px(wcs_a: WCS, a, wcs_b: WCS, b) -> np.ndarray:
    """Angular distance of pixel positions ``a`` and ``b`` through two WCSs, in pixels."""
    sky_a = SkyCoord(*wcs_a.all_pix2world(np.asarray(a), 0).T, unit="deg")
    sky_b = SkyCoord(*wcs_b.all_pix2world(np.asarray(b), 0).T, unit="deg")
    return sky_a.separation(sky_b).deg / wcs_a.proj_plane_pixel_scales()[0].value


def _wcs(header: fits.Header) -> WCS:
    return WCS(header, fix=False)


def _brightest(image: np.ndarray, count: int, margin: int = 30) -> np.ndarray:
    """(x, y) of the ``count`` brightest local maxima away from the edges."""
    from scipy import ndimage

    smooth = ndimage.uniform_filter(image, 5)
    peaks = smooth == ndimage.maximum_filter(smooth, 15)
    peaks[:margin], peaks[-margin:], peaks[:, :margin], peaks[:, -margin:] = (False,) * 4
    ys, xs = np.nonzero(peaks)
    order = np.argsort(smooth[ys, xs])[::-1][:count]
    return np.column_stack([xs[order], ys[order]]).astype(float)


@pytest.mark.realdata
def test_panoptes_aligned_frame_keeps_every_star_at_its_sky_position(real, tmp_path):
    folder = real / "panoptes-dslr"
    source = folder / "solved.fits.fz"
    command = [
        sys.executable, "-m", "donutguide.cli", "align", folder / "unsolved.fits", source,
        "--reference", folder / "unsolved.fits", "-o", tmp_path / "s.csv",
        "--write-aligned", tmp_path / "aligned", "--jobs", "1",
    ]  # fmt: skip
    result = subprocess.run(list(map(str, command)), capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
    frame = read_frame(source)
    assert "CHECKSUM" in frame.header  # the input's, which no longer fit the pixels
    data, header = _open_checked(tmp_path / "aligned" / "solved-aligned.fits")
    assert "CHECKSUM" in header and "DATASUM" in header
    assert any("WCS moved with the pixels" in line for line in header["HISTORY"])
    x, y = -header["DG_SHX"], -header["DG_SHY"]  # the star motion that was undone
    assert abs(x - 0.51) < 0.05 and abs(y - 1.70) < 0.05
    # the pixels moved by that much (measured on them) ...
    undone = Reference(frame.data.astype(float)).measure(data)
    assert undone.ok and abs(undone.x + x) < 0.03 and abs(undone.y + y) < 0.03
    # ... and the WCS with them: each star's sky position is the same through both
    stars = _brightest(frame.data.astype(float), 12)
    offsets = _separation_px(_wcs(frame.header), stars, _wcs(header), stars - [x, y])
    assert offsets.max() < 0.01, offsets
    unmoved = _separation_px(_wcs(frame.header), stars, _wcs(frame.header), stars - [x, y])
    assert unmoved.min() > 1.7  # what a copied WCS got wrong
    # the sky the frame does not cover: output rows past 699 - y and columns past 699 - x
    assert np.isnan(data[698:]).all() and np.isnan(data[:, 699:]).all()
    assert np.isfinite(data[:698, :699]).all()


def _sip_header(shape: tuple[int, int]) -> fits.Header:
    height, width = shape
    turn = np.radians(32.0)
    cd = 2.8e-4 * np.array([[-np.cos(turn), np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    header = fits.Header()
    header["NAXIS"], header["NAXIS1"], header["NAXIS2"] = 2, width, height
    header["CTYPE1"], header["CTYPE2"] = "RA---TAN-SIP", "DEC--TAN-SIP"
    header["CRVAL1"], header["CRVAL2"] = 303.2, 46.0
    header["CRPIX1"], header["CRPIX2"] = width / 2 + 7.3, height / 2 - 11.6
    for (i, j), value in np.ndenumerate(cd):
        header[f"CD{i + 1}_{j + 1}"] = value
    header["A_ORDER"] = header["B_ORDER"] = 3
    sip = {"A_2_0": 2e-5, "A_1_1": -1.1e-5, "A_0_2": 7e-6, "A_3_0": 4e-8, "A_1_2": -3e-8}
    sip |= {"B_2_0": -6e-6, "B_1_1": 1.4e-5, "B_0_2": 9e-6, "B_2_1": 5e-8, "B_0_3": -2e-8}
    header.update(sip)
    return header


@pytest.mark.parametrize(
    "rotation, scale", [(0.0, 1.0), (0.35, 1.0015), (-1.2, 0.997), (179.8, 1.0), (-179.9, 1.001)]
)
def test_a_similarity_moves_pixels_and_tan_sip_wcs_together(rotation, scale):
    shape = (300, 320)
    centre = ((shape[1] - 1) / 2, (shape[0] - 1) / 2)
    similarity = Similarity(2.3, -1.7, rotation=rotation, scale=scale, centre=centre)
    rng = np.random.default_rng(4)
    grid = np.stack(np.meshgrid(np.arange(5), np.arange(5)), axis=-1).reshape(-1, 2)
    reference_xy = 60.0 + 45.0 * grid + rng.uniform(-3, 3, size=(25, 2))  # well apart
    frame_xy = reference_xy @ similarity.matrix.T + similarity.offset
    flux = np.full(25, 1e5)
    psf = Gaussian(4.0)
    frame = star_electrons(shape, Stars(frame_xy[:, 0], frame_xy[:, 1], flux), psf)
    header = _sip_header(shape)
    hdu = aligned_hdu(Frame(frame, header), similarity)
    # the stars are where the reference has them (centroids of the resampled pixels)
    yy, xx = np.mgrid[-8:9, -8:9]
    found = []
    for x, y in np.rint(reference_xy).astype(int):
        box = hdu.data[y - 8 : y + 9, x - 8 : x + 9].astype(float)
        found.append((x + (box * xx).sum() / box.sum(), y + (box * yy).sum() / box.sum()))
    found = np.array(found)
    assert np.abs(found - reference_xy).max() < 0.01
    # and the aligned WCS sees them at the sky position the input's WCS gives
    offsets = _separation_px(_wcs(header), frame_xy, _wcs(hdu.header), found)
    assert offsets.max() < 0.01, offsets
    exact = _separation_px(_wcs(header), frame_xy, _wcs(hdu.header), reference_xy)
    assert exact.max() < 1e-5


def test_uncovered_pixels_are_nan_and_covered_ones_are_not():
    data = np.arange(50 * 60, dtype=np.uint16).reshape(50, 60) % 97 + 1000.0
    moved = aligned_pixels(data, Similarity(3.5, -2.25))
    # output pixel (x, y) shows the frame at (x + 3.5, y - 2.25)
    covered = np.zeros((50, 60), bool)
    covered[3:, :56] = True
    assert np.array_equal(np.isfinite(moved), covered)
    turned = aligned_pixels(data, Similarity(0.0, 0.0, rotation=5.0, centre=(29.5, 24.5)))
    assert np.isnan(turned[0, 0]) and np.isnan(turned[-1, -1]) and np.isfinite(turned[25, 30])


def test_stale_checksums_are_replaced(data, tmp_path):
    source = tmp_path / "frame.fits"
    pixels = read_frame(data / "J17490840-002.fit.gz")
    fits.PrimaryHDU(pixels.data, header=pixels.header).writeto(source, checksum=True)
    row = Row(str(source), "g", 0.0, 20.0, "V", x=0.73, y=-2.29, ok=True, rotation=0.0, scale=1.0)
    assert write_aligned([row], tmp_path / "out") == 1
    moved, header = _open_checked(tmp_path / "out" / "frame-aligned.fits")
    assert header["DATASUM"] != fits.getheader(source)["DATASUM"]
    assert np.isnan(moved[:, -1]).all() and np.isnan(moved[:3]).all()


def _polynomial(header: fits.Header, prefix: str, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Sum of ``prefix``i_j · u^i · v^j over the header's coefficients."""
    total = np.zeros_like(u)
    for key, value in header.items():
        match = re.fullmatch(rf"{prefix}_(\d+)_(\d+)", key)
        if match:
            total += value * u ** int(match[1]) * v ** int(match[2])
    return total


def test_the_inverse_sip_polynomials_turn_with_the_pixels():
    header = _sip_header((300, 320))
    header["AP_ORDER"] = header["BP_ORDER"] = 2
    header.update({"AP_1_0": 1e-4, "AP_2_0": -2e-5, "AP_0_2": 5e-6})
    header.update({"BP_0_1": -3e-4, "BP_1_1": 1e-5})
    similarity = Similarity(1.0, 2.0, rotation=0.8, scale=1.003, centre=(159.5, 149.5))
    moved = aligned_hdu(Frame(np.zeros((300, 320)), header), similarity).header
    matrix = similarity.matrix
    v = np.random.default_rng(1).uniform(-150, 150, size=(2, 50))
    u = matrix @ v  # the old intermediate pixel offsets of the same sky points
    old = u + np.vstack([_polynomial(header, p, *u) for p in ("AP", "BP")])
    new = v + np.vstack([_polynomial(moved, p, *v) for p in ("AP", "BP")])
    assert np.abs(np.linalg.solve(matrix, old) - new).max() < 1e-9
