"""The motion of a field between two frames: a similarity transform, composed and inverted.

A measured `Shift` says where each reference pixel lies in the frame: a star at ``p``
in the reference sits at ``f = c + t + scale·R(rotation)·(p − c)`` (``c`` the centre the
motion is given at, ``t`` the motion there). Once the field turns, motions are not
vectors: the motion from frame A to frame B is not the difference of their motions
against the reference, and undoing a motion is not negating it. They compose as maps::

    a_to_b = reference_to_b.after(reference_to_a.inverse())

which is what every chain of frames (a stacked reference, closure over three frames,
re-measuring a frame moved back) must use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from donutguide.errors import InputError
from donutguide.measure.shift import frame_centre

__all__ = ["Similarity", "frame_centre"]


@dataclass(frozen=True)
class Similarity:
    """Where each reference pixel lies in the frame (0-based, x = column, y = row).

    Parameters
    ----------
    x, y : float
        Star motion at ``centre``, in pixels.
    rotation : float
        Degrees the stars turned about ``centre``, positive from +x toward +y.
    scale : float
        Star separations in the frame over the reference's.
    centre : (float, float)
        The point (x, y) the motion is given at.
    """

    x: float
    y: float
    rotation: float = 0.0
    scale: float = 1.0
    centre: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        values = (self.x, self.y, self.rotation, self.scale, *self.centre)
        if not all(math.isfinite(float(v)) for v in values) or not self.scale > 0:
            msg = (
                f"a similarity needs finite x, y, rotation and centre and a scale > 0, got "
                f"x={self.x!r}, y={self.y!r}, rotation={self.rotation!r}, scale={self.scale!r}, "
                f"centre={self.centre!r}"
            )
            raise InputError(msg)

    @classmethod
    def from_shift(cls, shift, centre: tuple[float, float]) -> Similarity:
        """The motion a `Shift` (or anything with x, y, rotation, scale) measured at ``centre``."""
        return cls(
            float(shift.x),
            float(shift.y),
            float(getattr(shift, "rotation", 0.0)),
            float(getattr(shift, "scale", 1.0)),
            (float(centre[0]), float(centre[1])),
        )

    @classmethod
    def from_affine(
        cls, matrix: np.ndarray, offset: np.ndarray, centre: tuple[float, float]
    ) -> Similarity:
        """The similarity ``f = matrix·p + offset``, its motion given at ``centre``."""
        matrix = np.asarray(matrix, dtype=float)
        centre_ = np.asarray(centre, dtype=float)
        x, y = matrix @ centre_ + np.asarray(offset, dtype=float) - centre_
        rotation = math.degrees(math.atan2(matrix[1, 0], matrix[0, 0]))
        scale = math.hypot(matrix[0, 0], matrix[1, 0])
        return cls(float(x), float(y), rotation, scale, (float(centre_[0]), float(centre_[1])))

    @property
    def is_shift(self) -> bool:
        """True when there is no turn and no change of scale."""
        return self.rotation == 0.0 and self.scale == 1.0

    @property
    def matrix(self) -> np.ndarray:
        """The 2×2 linear part M, acting on (x, y): ``f = M p + offset``."""
        turn = math.radians(self.rotation)
        cos, sin = math.cos(turn), math.sin(turn)
        return self.scale * np.array([[cos, -sin], [sin, cos]])

    @property
    def offset(self) -> np.ndarray:
        """The constant part, (x, y): ``f = M p + offset``."""
        centre = np.asarray(self.centre, dtype=float)
        return centre + np.array([self.x, self.y]) - self.matrix @ centre

    def apply(self, points) -> np.ndarray:
        """Where reference pixels ``points`` ((x, y) or an (n, 2) array) lie in the frame."""
        points = np.asarray(points, dtype=float)
        return points @ self.matrix.T + self.offset

    def about(self, centre: tuple[float, float]) -> Similarity:
        """The same map, its motion given at ``centre`` (the motion of that pixel)."""
        return Similarity.from_affine(self.matrix, self.offset, centre)

    def after(self, first: Similarity) -> Similarity:
        """``first`` then this map (reference → A, then A → B gives reference → B).

        The result's motion is given at ``first``'s centre.
        """
        matrix = self.matrix @ first.matrix
        offset = self.matrix @ first.offset + self.offset
        return Similarity.from_affine(matrix, offset, first.centre)

    def inverse(self) -> Similarity:
        """The map back: where each frame pixel lies in the reference (same centre)."""
        matrix = np.linalg.inv(self.matrix)
        return Similarity.from_affine(matrix, -matrix @ self.offset, self.centre)
