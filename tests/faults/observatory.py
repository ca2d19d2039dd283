"""A dry-run observatory for the fault suite: its configuration, its frames, its guider."""

from __future__ import annotations

import contextlib
import gzip
import zlib
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from astropy.io import fits

from tests.guide.test_guide_cli import DRY_RUN as GUIDE_DRY_RUN
from tests.guide.test_real_servers import Guiding
from tests.helpers import rendered_pair

__all__ = [
    "DRY_RUN",
    "Guiding",
    "frames",
    "guided",
    "gzip_bomb",
    "observatory",
    "peak_memory",
    "write",
]

DRY_RUN = GUIDE_DRY_RUN + "give_up = 2.0\nfile_settle = 0.2\n"  # [run] is its last table


def observatory(folder: Path, text: str = DRY_RUN) -> Path:
    """Write ``observatory.toml`` and make the watched folder; return the file."""
    config = folder / "observatory.toml"
    config.write_text(text, encoding="utf-8")
    (folder / "frames").mkdir(exist_ok=True)
    return config


def frames(shift=(1.5, -0.75), seed: int = 0):
    """A reference and a frame of one field, the stars moved by ``shift``."""
    reference, frame, _ = rendered_pair(shift, shape=(128, 128), seed=seed)
    return reference, frame


def write(path: Path, image: np.ndarray, header: dict) -> None:
    """Write ``image`` as float32 FITS, through a temporary name as camera programs do."""
    partial = path.with_name(path.name + ".part")
    fits.PrimaryHDU(image.astype(np.float32), fits.Header(header)).writeto(partial)
    partial.rename(path)


@contextlib.contextmanager
def guided(config: Path, reference: np.ndarray | None = None, header=None) -> Iterator[Guiding]:
    """`donutguide guide` on ``config`` for the block, ``reference`` (when given) its first
    frame, ``a-reference.fits``; stopped by SIGTERM after the block, and it must stop cleanly."""
    process = Guiding(config)
    try:
        process.wait_ready()
        if reference is not None:
            first = config.parent / "frames" / "a-reference.fits"
            write(first, reference, {"OBJECT": "F"} if header is None else header)
            process.wait_for(1)
        yield process
    finally:
        code = process.stop()
    assert code == 0, process.output()


def gzip_bomb(path: Path, declared: tuple[int, int] | None, inflated: int) -> int:
    """A gzip FITS file inflating to ``inflated`` bytes of zeros after a small header.

    ``declared`` is the (height, width) of 16-bit pixels its primary header claims;
    None: the primary holds nothing and the zeros follow as if an extension did. The
    zeros are one compressed segment repeated (flushed so that each stands alone),
    so a gigabyte bomb takes a moment to write. Returns the file's size in bytes.
    """
    header = fits.Header([("SIMPLE", True), ("BITPIX", 16)])
    header["NAXIS"] = 0 if declared is None else 2
    if declared is not None:
        header["NAXIS2"], header["NAXIS1"] = declared
        header["EXTEND"] = True
    head = header.tostring().encode("ascii")
    squeeze = zlib.compressobj(9, zlib.DEFLATED, -15)
    start = squeeze.compress(head) + squeeze.flush(zlib.Z_FULL_FLUSH)
    chunk = 1 << 24
    segment = squeeze.compress(bytes(chunk)) + squeeze.flush(zlib.Z_FULL_FLUSH)
    with open(path, "wb") as out:
        out.write(gzip.compress(b"")[:10])  # a gzip member's header
        out.write(start)
        for _ in range(inflated // chunk):
            out.write(segment)
        out.write(squeeze.flush())
        out.write(bytes(8))  # a trailer that does not add up: a hostile file needs none
    return path.stat().st_size


def peak_memory(pid: int) -> int:
    """Peak resident memory of process ``pid`` so far, in bytes (Linux ``VmHWM``)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    msg = f"no VmHWM in /proc/{pid}/status"
    raise RuntimeError(msg)
