"""The options of a localization solve, checked in one place.

:class:`SolveOptions` holds every option of
:meth:`~coopdiag.cooperation.localization.LocalizationProblem.solve` but the data; its
constructor refuses a bad value with a :class:`~coopdiag.errors.ArgumentError` naming
the option and the values it accepts. :func:`check_solver`, :func:`check_backend`,
:func:`check_sigma`, :func:`check_distances` and :func:`check_start` check the problem's
solver and backend, the range noise, the ranges and the start.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation import as_real_array, check_finite
from coopdiag.cooperation import integrity
from coopdiag.cooperation.solvers import public_names
from coopdiag.errors import ArgumentError, DimensionError

__all__ = [
    "LOSSES",
    "METHODS",
    "SolveOptions",
    "check_backend",
    "check_distances",
    "check_sigma",
    "check_solver",
    "check_start",
    "numba_available",
]

METHODS = ("gauss-newton", "levenberg-marquardt")
LOSSES = ("linear", "huber")
BACKENDS = ("auto", "numpy", "numba")


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


@dataclass(frozen=True)
class SolveOptions:
    """Validated options of a solve (meanings: ``LocalizationProblem.solve``).

    Raises
    ------
    ArgumentError
        A value outside its documented range (the message names the option).
    """

    method: str = "gauss-newton"
    max_iter: int = 50
    tol: float = 1e-10
    loss: str = "linear"
    huber_delta: float | None = None
    covariance: bool | None = None
    two_phase: bool = True
    cg_rtol: float = 1e-8
    cg_max_iter: int = 500
    false_alarm: float = integrity.FALSE_ALARM
    max_dop: float = integrity.MAX_DOP
    starts: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ArgumentError(
                f"method: expected 'gauss-newton' or 'levenberg-marquardt', received "
                f"{self.method!r}"
            )
        if self.loss not in LOSSES:
            raise ArgumentError(f"loss: expected 'linear' or 'huber', received {self.loss!r}")
        if not (isinstance(self.max_iter, (int, np.integer)) and self.max_iter >= 1):
            raise ArgumentError(
                f"max_iter: expected a positive integer, received {self.max_iter!r}"
            )
        if not (np.isfinite(self.tol) and self.tol > 0):
            raise ArgumentError(
                f"tol: expected a positive finite number, received {self.tol!r}"
            )
        if not (np.isfinite(self.cg_rtol) and 0 < self.cg_rtol < 1):
            raise ArgumentError(
                f"cg_rtol: expected a number in (0, 1), received {self.cg_rtol!r}"
            )
        if not (isinstance(self.cg_max_iter, (int, np.integer)) and self.cg_max_iter >= 1):
            raise ArgumentError(
                f"cg_max_iter: expected a positive integer, received {self.cg_max_iter!r}"
            )
        hd = self.huber_delta
        if hd is not None and not (np.isfinite(hd) and hd > 0):
            raise ArgumentError(
                f"huber_delta: expected a positive finite number, received {hd!r}"
            )
        fa = self.false_alarm
        if not (np.isfinite(fa) and 0.0 < fa < 0.5):
            raise ArgumentError(
                f"false_alarm: expected a probability in (0, 0.5), received {fa!r}"
            )
        if not (np.isfinite(self.max_dop) and self.max_dop > 0):
            raise ArgumentError(
                f"max_dop: expected a positive number, received {self.max_dop!r}"
            )
        if not (_is_int(self.starts) and self.starts >= 0):
            raise ArgumentError(
                f"starts: expected a number of restarts >= 0, received {self.starts!r}"
            )

    @property
    def gauss_newton(self) -> bool:
        """Gauss–Newton (else Levenberg–Marquardt)."""
        return self.method == "gauss-newton"


def check_solver(solver: str) -> None:
    """Refuse a ``solver=`` that is neither ``"auto"`` nor a public solver of the table."""
    names = ("auto", *public_names())
    if solver not in names:
        listed = ", ".join(repr(n) for n in names[:-1]) + f" or {names[-1]!r}"
        raise ArgumentError(f"solver: expected {listed}, received {solver!r}")


def numba_available() -> bool:
    """Whether numba imports (the compiled backend)."""
    try:
        import numba  # noqa: F401
    except ImportError:  # pragma: no cover - numba is a core dependency
        return False
    return True


def check_backend(backend: str, numba_available: bool) -> str:
    """The backend to use for ``backend=`` (``"auto"``: numba when it imports)."""
    if backend not in BACKENDS:
        raise ArgumentError(
            f"backend: expected 'auto', 'numpy' or 'numba', received {backend!r}"
        )
    if backend == "auto":
        return "numba" if numba_available else "numpy"
    if backend == "numba" and not numba_available:
        raise ArgumentError("backend: 'numba' requested but numba cannot be imported")
    return backend


def check_sigma(sigma: float | ArrayLike | None, m: int) -> NDArray[np.float64] | None:
    """Range standard deviations per pair, (m,), or None (estimate from the batch)."""
    if sigma is None:
        return None
    if isinstance(sigma, bool | np.bool_) or np.asarray(sigma).dtype == np.bool_:
        raise ArgumentError(
            f"sigma: expected a range standard deviation in metres, received {sigma!r}"
        )
    try:
        sig = as_real_array(sigma, "sigma")
    except DimensionError as exc:  # a string or complex sigma is a bad option value
        raise ArgumentError(str(exc)) from None
    if sig.ndim == 0:
        sig = np.full(m, float(sig))
    if sig.shape != (m,) or not (sig.min(initial=1.0) > 0 and sig.max(initial=1.0) < np.inf):
        raise ArgumentError(
            f"sigma: expected a positive finite scalar or ({m},) array (one range "
            f"standard deviation per pair), received {np.asarray(sigma)!r}; pass None "
            "to estimate it from the batch (or skip the consistency test)"
        )
    return sig


def check_distances(distances: ArrayLike, pairs: NDArray[np.intp]) -> NDArray[np.float64]:
    """Ranges of shape (..., m), >= 0 where finite (NaN = not measured)."""
    D = as_real_array(distances, "distances")
    m = pairs.shape[0]
    if D.ndim < 1 or D.shape[-1] != m:
        raise DimensionError(
            f"distances: expected shape (..., {m}) (one range per pair), received "
            f"shape {D.shape}"
        )
    if D.size == 0:
        raise DimensionError(
            f"distances: an empty batch (shape {D.shape}); pass at least one problem"
        )
    with np.errstate(invalid="ignore"):
        bad = (D < 0) | np.isposinf(D)
    if bad.any():
        where = tuple(int(v) for v in np.argwhere(bad)[0])
        s = where[-1]
        raise DimensionError(
            f"distances: expected ranges >= 0 (NaN = not measured), received {D[where]!r} "
            f"at index {where}, pair {s} = {pairs[s].tolist()}"
        )
    return D


def check_start(
    x0: ArrayLike | None, batch_shape: tuple[int, ...], k: int
) -> NDArray[np.float64] | None:
    """The start broadcast over the batch, (B, k, 2) (a copy), or None."""
    if x0 is None:
        return None
    X0 = as_real_array(x0, "x0")
    if X0.ndim < 2 or X0.shape[-2:] != (k, 2):
        raise DimensionError(
            f"x0: expected shape ({k}, 2) or (..., {k}, 2), received shape {X0.shape}"
        )
    check_finite(X0, "x0")
    B = int(np.prod(batch_shape, dtype=np.int64))
    try:
        return np.broadcast_to(X0, (*batch_shape, k, 2)).reshape(B, k, 2).copy()
    except ValueError:
        raise DimensionError(
            f"x0: expected a shape broadcastable to {(*batch_shape, k, 2)}, received "
            f"{X0.shape}"
        ) from None
