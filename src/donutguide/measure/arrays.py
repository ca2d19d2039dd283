"""Array helpers that cost a fraction of numpy's general ones on the measurement's arrays.

`nonzero` gives what ``np.nonzero`` gives for a 2-D or 3-D boolean array: numpy walks
such an array index by index (6.9 ms over a 2048x2048 mask holding a few thousand
True, ~0.5 ms for a flat search and a division).
"""

from __future__ import annotations

import numpy as np

__all__ = ["nonzero"]


def nonzero(mask: np.ndarray) -> tuple[np.ndarray, ...]:
    """The indices of the True elements of ``mask``, one array per axis, in C order."""
    return np.unravel_index(np.flatnonzero(mask), mask.shape)
