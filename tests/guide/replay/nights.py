"""The real nights copied into tests/data/guiding (see its README.md)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["NIGHTS", "night"]

FOLDER = Path(__file__).resolve().parents[2] / "data" / "guiding"
NIGHTS = tuple(f"phd2-performance-dataset{n:02d}" for n in (1, 2, 3, 4))


def night(name: str) -> Path:
    """The gzip-compressed guide log of night ``name``."""
    return FOLDER / f"{name}.txt.gz"
