"""Matplotlib, headless, for the report's figures."""

from __future__ import annotations

from pathlib import Path

__all__ = ["figure"]


def figure(path: Path, draw, size=(7, 4)) -> str:
    """Draw with ``draw(axes)`` into ``path`` and return its file name."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(figsize=size, constrained_layout=True)
    draw(axes)
    axes.grid(alpha=0.3)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path.name
