# mypy: allow-untyped-defs
"""The 2-D Euclidean distance of the compiled loops, without ``hypot``'s cost.

``math.hypot`` scales its arguments against overflow and underflow of ``dx^2 + dy^2``
and costs about 15 ns a call, ``sqrt(dx^2 + dy^2)`` about 2.5 ns (a compiled loop of
1e7 calls on the project's 2-core machine); when the sum of squares is a normal number
well inside the float range the two agree to 2 ulp. Outside (differences below about
1e-145 or above 1e150, or not finite) :func:`dist2d` is ``hypot`` itself, so no input
gets a different answer than ``hypot``'s beyond rounding.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["dist2d"]

#: The sums of squares between these use ``sqrt`` (no digit lost, no overflow).
_LOW = 1e-290
_HIGH = 1e300


@njit(cache=True, inline="always")
def dist2d(dx, dy):  # pragma: no cover
    """``hypot(dx, dy)``: the Euclidean length of (dx, dy), to 2 ulp."""
    q = dx * dx + dy * dy
    if _LOW < q < _HIGH:
        return math.sqrt(q)
    return math.hypot(dx, dy)
