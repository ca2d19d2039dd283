"""The result of one measurement: how far the stars moved."""

from __future__ import annotations

import enum
import math
from dataclasses import asdict, dataclass

__all__ = ["Reason", "Shift", "frame_centre"]


def frame_centre(shape: tuple[int, ...]) -> tuple[float, float]:
    """The centre (x, y) of a frame of ``shape`` (rows, columns): ((w − 1)/2, (h − 1)/2),
    where `Shift.x` and `Shift.y` give the motion."""
    height, width = shape[:2]
    return ((width - 1) / 2, (height - 1) / 2)


class Reason(str, enum.Enum):
    """Why a measurement is or is not trusted: the code behind `Shift.reason`'s words.

    The values are stable strings, for logs and tables.
    """

    TRUSTED = "trusted"
    EMPTY = "empty"  #: the frame (or the reference) holds no variation at all (constant pixels)
    BLANK = "blank"  #: the frame (or the reference) shows no stars, only noise
    NO_PEAK = "no_peak"  #: no correlation peak stands out of the noise
    BEYOND_SEARCH = "beyond_search"  #: the peak lies at or past the edge of the search
    UNLIKE = "unlike"  #: the frame correlates negatively with the reference
    UNCERTAIN = "uncertain"  #: the uncertainty exceeds the largest trusted
    AMBIGUOUS = "ambiguous"  #: another place lines up almost as well in 2-D
    WRONG_MATCH = "wrong_match"  #: more light than the reference, lining up only weakly
    NOT_ALIGNED = "not_aligned"  #: the strips do not line up in 2-D
    STARS_MISSING = "stars_missing"  #: the reference's stars are not where the motion puts them
    STARS_UNKNOWN = "stars_unknown"  #: the frame's stars are not in the reference there
    NOT_FINITE = "not_finite"  #: the shift is not a number

    def __str__(self) -> str:
        return self.value

    @property
    def another_field(self) -> bool:
        """Whether the refusal is what a frame of another field gives (not cloud or noise)."""
        return self in _ANOTHER_FIELD


_ANOTHER_FIELD = frozenset(
    {
        Reason.NO_PEAK,
        Reason.BEYOND_SEARCH,
        Reason.UNLIKE,
        Reason.AMBIGUOUS,
        Reason.WRONG_MATCH,
        Reason.NOT_ALIGNED,
        Reason.STARS_MISSING,
        Reason.STARS_UNKNOWN,
        Reason.NOT_FINITE,
    }
)


@dataclass(frozen=True)
class Shift:
    """Motion of the stars in a frame relative to the reference, in pixels.

    A star at ``p`` in the reference sits at ``c + (x, y) + scale * R(rotation) (p - c)``
    in the frame, ``c`` the frame centre ((width - 1) / 2, (height - 1) / 2); with no
    turn and no change of scale, at ``(x0 + x, y0 + y)``. The guide correction is the
    negative of the shift.

    Attributes
    ----------
    x, y : float
        Star motion at the frame centre along columns (numpy axis 1) and rows
        (numpy axis 0).
    ok : bool
        False when the measurement must not be used (for guiding or aligning).
    reason : str
        Why ``ok`` is False, in words; empty when ``ok`` is True.
    sigma_x, sigma_y : float
        One-sigma uncertainty of ``x`` and ``y`` in pixels, from the scatter of what
        the pixels' tiles (or the projections' strips) each say: it holds misfit as
        well as noise.
    significance_x, significance_y : float
        Height of the correlation peak in units of the spread that noise alone
        would give it. A frame without stars gives at most about 4.
    flux_ratio : float
        Star signal in the frame relative to the reference (1 = unchanged,
        0.03 = 3 % transmission through cloud).
    similarity : float
        Noise-corrected correlation coefficient of the frame's strip sums with
        the reference's once moved by the shift, a coarse 2-D check: near 1 for
        the same stars, near 0 for another field. NaN for frames too small to
        have strips (under 80 px).
    defects : int
        Pixels repaired as cosmic rays, hot pixels or other sharp defects.
    rotation : float
        Degrees the stars turned about the frame centre, positive from +x toward +y
        (0 unless the turn is measured clearly).
    scale : float
        Star separations in the frame over the reference's (1 unless measured clearly).
    code : Reason
        Why the measurement is (``Reason.TRUSTED``) or is not trusted; ``reason`` is
        its words. Decide on the code, never on the words.
    """

    x: float
    y: float
    ok: bool = True
    reason: str = ""
    sigma_x: float = math.nan
    sigma_y: float = math.nan
    significance_x: float = math.nan
    significance_y: float = math.nan
    flux_ratio: float = math.nan
    similarity: float = math.nan
    defects: int = 0
    rotation: float = 0.0
    scale: float = 1.0
    code: Reason = Reason.TRUSTED

    def as_dict(self) -> dict:
        """Return the fields as a plain ``dict`` (for JSON and tables)."""
        return asdict(self)

    def __str__(self) -> str:
        state = "ok" if self.ok else f"rejected: {self.reason}"
        return f"Shift(x={self.x:+.3f} px, y={self.y:+.3f} px, {state})"
