"""The reference library: one reference frame per field, filter, binning, sub-frame
and pier side, kept on disk so that returning to a field puts the stars back on
the same pixels, tonight or next month.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

__all__ = ["ReferenceLibrary", "describe_key", "reference_key"]


def _binning(value) -> int:
    """A header's binning (1, 2, '2', 2.0) as a whole number; 1 when absent or odd."""
    try:
        binning = int(float(value))
    except (TypeError, ValueError):
        return 1
    return binning if binning >= 1 else 1


def reference_key(header, shape) -> dict:
    """What a frame must share with a reference: field, filter, binning, size, pier side."""
    get = (lambda k: header.get(k)) if header is not None else (lambda k: None)
    side = str(get("PIERSIDE") or "").strip().lower()
    return {
        "field": str(get("OBJECT") or ""),
        "filter": str(get("FILTER") or ""),
        "binning": str(_binning(get("XBINNING"))),
        "shape": list(shape),
        "pier_side": side if side in ("east", "west") else "",
    }


def describe_key(key: dict) -> str:
    """A reference key in words: ``field M13, filter V, bin 1, 2048x2048, pier west``."""
    height, width = key["shape"]
    parts = [
        f"field {key['field'] or '(unnamed)'}",
        f"filter {key['filter'] or '(none)'}",
        f"bin {key['binning']}",
        f"{width}x{height}",
    ]
    if key["pier_side"]:
        parts.append(f"pier {key['pier_side']}")
    return ", ".join(parts)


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
