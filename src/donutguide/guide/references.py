"""The reference library: one reference frame per field, filter, binning, sub-frame
and pier side (a `FrameFacts.reference_key`), kept on disk so that returning to a
field puts the stars back on the same pixels, tonight or next month.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from donutguide.sources.facts import describe_key

__all__ = ["ReferenceLibrary"]


class ReferenceLibrary:
    """Reference frames on disk, one ``.npy`` per key, with a JSON index.

    The index holds the key and a SHA-256 of the pixels; a file that does not load,
    is not a 2-D image of the key's shape, or does not match its checksum (a disk
    error, a copy cut short) is set aside as ``NAME.corrupt-TIME.npy``, said through
    ``on_problem``, and the field starts afresh from its next frame.

    Parameters
    ----------
    folder : path-like
        The library's folder (made when missing).
    on_problem : callable, optional
        ``on_problem(message)`` is told of each file set aside.
    """

    def __init__(self, folder: str | Path, on_problem: Callable[[str], None] | None = None):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.on_problem = on_problem or (lambda message: None)

    @staticmethod
    def _name(key: dict) -> str:
        text = json.dumps(key, sort_keys=True)
        return hashlib.sha1(text.encode()).hexdigest()[:16]

    def load(self, key: dict) -> np.ndarray | None:
        """The reference kept for ``key``, or None (none kept, or the file was corrupt)."""
        path = self.folder / f"{self._name(key)}.npy"
        if not path.exists():
            return None
        try:
            image = np.load(path, allow_pickle=False)
            problem = _problem(image, key, _recorded_digest(path.with_suffix(".json")))
        except (OSError, ValueError, EOFError) as error:
            problem = f"it does not load ({error})"
        if problem is None:
            return image
        aside = path.with_name(f"{path.stem}.corrupt-{time.strftime('%Y%m%dT%H%M%S')}.npy")
        try:
            path.replace(aside)
        except OSError as error:
            aside = Path(f"(not moved: {error})")
        self.on_problem(
            f"the stored reference for {describe_key(key)} is corrupt: {problem}; set aside "
            f"as {aside.name}, the field's next frame becomes its reference"
        )
        return None

    def save(self, key: dict, image: np.ndarray) -> Path:
        name = self._name(key)
        path = self.folder / f"{name}.npy"
        image = np.ascontiguousarray(image)
        temporary = path.with_suffix(".tmp.npy")
        np.save(temporary, image)
        temporary.replace(path)  # never a half-written reference
        index = {"key": key, "sha256": _digest(image)}
        (self.folder / f"{name}.json").write_text(json.dumps(index, sort_keys=True))
        return path


def _digest(image: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(image).tobytes()).hexdigest()


def _recorded_digest(index: Path) -> str | None:
    """The checksum an index file records; None for an index from before checksums."""
    try:
        recorded = json.loads(index.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return recorded.get("sha256") if isinstance(recorded, dict) else None


def _problem(image: np.ndarray, key: dict, digest: str | None) -> str | None:
    """What is wrong with a loaded reference, or None."""
    shape = tuple(key.get("shape", ()))
    if image.ndim != 2 or image.dtype.kind not in "uif" or image.shape != shape:
        return f"it holds {image.dtype} data of shape {image.shape}, not a {shape} image"
    if digest is not None and _digest(image) != digest:
        return "its pixels do not match the checksum saved with them"
    return None
