"""The reference library: one reference frame per field, filter, binning, sub-frame
and pier side (a `FrameFacts.reference_key`), kept on disk so that returning to a
field puts the stars back on the same pixels, tonight or next month.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

__all__ = ["ReferenceLibrary"]


class ReferenceLibrary:
    """Reference frames on disk, one ``.npy`` per key, with a JSON index."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)

    @staticmethod
    def _name(key: dict) -> str:
        text = json.dumps(key, sort_keys=True)
        return hashlib.sha1(text.encode()).hexdigest()[:16]

    def load(self, key: dict) -> np.ndarray | None:
        path = self.folder / f"{self._name(key)}.npy"
        return np.load(path) if path.exists() else None

    def save(self, key: dict, image: np.ndarray) -> Path:
        name = self._name(key)
        path = self.folder / f"{name}.npy"
        temporary = path.with_suffix(".tmp.npy")
        np.save(temporary, np.asarray(image))
        temporary.replace(path)  # never a half-written reference
        (self.folder / f"{name}.json").write_text(json.dumps(key, sort_keys=True))
        return path
