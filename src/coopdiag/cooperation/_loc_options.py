"""The options of a localization solve, checked in one place.

:class:`SolveOptions` holds every option of
:meth:`~coopdiag.cooperation.localization.LocalizationProblem.solve` but the data; its
constructor refuses a bad value with a :class:`~coopdiag.errors.ArgumentError` naming
the option and the values it accepts. :func:`check_solver`, :func:`check_backend`,
:func:`check_sigma`, :func:`check_distances` and :func:`check_start` check the problem's
solver and backend, the range noise, the ranges and the start; :func:`check_tol` and
:func:`check_cg_rtol` are the ranges of the two tolerances, shared with
:class:`~coopdiag.simulation.options.EngineOptions`. The scalar checkers themselves are
those of :mod:`coopdiag._validation` (docs/architecture.md, "Errors").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation import (
    as_real_array,
    check_choice,
    check_finite,
    check_flag,
    check_int,
    check_number,
    check_seed,
)
from coopdiag.cooperation import integrity
from coopdiag.cooperation._loc_limits import MAX_SOLVE_BYTES
from coopdiag.cooperation.solvers import public_names
from coopdiag.errors import ArgumentError, DimensionError

__all__ = [
    "LOSSES",
    "METHODS",
    "SolveOptions",
    "check_backend",
    "check_cg_rtol",
    "check_distances",
    "check_sigma",
    "check_solver",
    "check_start",
    "check_tol",
    "numba_available",
]

METHODS = ("gauss-newton", "levenberg-marquardt")
LOSSES = ("linear", "huber")
BACKENDS = ("auto", "numpy", "numba")


def check_tol(value: object, name: str = "tol") -> float:
    """A step tolerance: a finite number > 0 (``tol=``, ``EngineOptions.iterative_tol``)."""
    return check_number(value, name, low=0.0, low_open=True)


def check_cg_rtol(value: object, name: str = "cg_rtol") -> float:
    """A conjugate-gradient relative tolerance, in (0, 1) (``cg_rtol=``,
    ``EngineOptions.iterative_cg_rtol``)."""
    return check_number(value, name, low=0.0, high=1.0, low_open=True, high_open=True)


@dataclass(frozen=True)
class SolveOptions:
    """Validated options of a solve (meanings: ``LocalizationProblem.solve``).

    Every field is checked by the scalar checkers of :mod:`coopdiag._validation`: an
    integer option refuses a bool, a float or a string; a flag refuses anything that is
    not a bool; a number refuses a bool, a string and None (but for ``huber_delta`` and
    ``covariance``, where None means "the default"); ``seed`` is checked even when
    ``starts=0`` (it is unused then, but a bad seed is a mistake either way);
    ``max_bytes`` is a number > 0 (an int, or a float: ``2e9``, ``float("inf")`` for no
    limit; not NaN, not a bool or a string).

    Raises
    ------
    ArgumentError
        A value of the wrong type or outside its documented range (the message names
        the option, what it accepts and the value received).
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
    recover: bool = True
    starts: int = 0
    seed: int = 0
    max_bytes: float = MAX_SOLVE_BYTES
    #: Huber only: run the least-squares pass before the robust one (default). Internal:
    #: the recovery's inlier restarts (:func:`coopdiag.cooperation.inlier_restarts.restart_inliers`)
    #: start the robust pass at a fit that left the excluded ranges out, which the
    #: least-squares pass on every range would pull back to the outliers.
    linear_pass: bool = True

    def __post_init__(self) -> None:
        check_choice(self.method, "method", METHODS)
        check_choice(self.loss, "loss", LOSSES)
        check_int(self.max_iter, "max_iter", low=1)
        check_tol(self.tol)
        check_cg_rtol(self.cg_rtol)
        check_int(self.cg_max_iter, "cg_max_iter", low=1)
        if self.huber_delta is not None:
            check_number(self.huber_delta, "huber_delta", low=0.0, low_open=True)
        if self.covariance is not None:
            check_flag(self.covariance, "covariance")
        check_flag(self.two_phase, "two_phase")
        check_flag(self.recover, "recover")
        check_flag(self.linear_pass, "linear_pass")
        check_number(self.false_alarm, "false_alarm", low=0.0, high=0.5, low_open=True,
                     high_open=True)
        check_number(self.max_dop, "max_dop", low=0.0, low_open=True)
        check_int(self.starts, "starts", low=0)
        check_seed(self.seed)
        check_number(self.max_bytes, "max_bytes", low=0.0, low_open=True, finite=False)

    @property
    def gauss_newton(self) -> bool:
        """Gauss–Newton (else Levenberg–Marquardt)."""
        return self.method == "gauss-newton"


def check_solver(solver: object) -> None:
    """Refuse a ``solver=`` that is neither ``"auto"`` nor a public solver of the table."""
    check_choice(solver, "solver", ("auto", *public_names()))


def numba_available() -> bool:
    """Whether numba imports (the compiled backend)."""
    try:
        import numba  # noqa: F401
    except ImportError:  # pragma: no cover - numba is a core dependency
        return False
    return True


def check_backend(backend: object, numba_available: bool) -> str:
    """The backend to use for ``backend=`` (``"auto"``: numba when it imports)."""
    check_choice(backend, "backend", BACKENDS)
    if backend == "auto":
        return "numba" if numba_available else "numpy"
    if backend == "numba" and not numba_available:
        raise ArgumentError("backend: 'numba' requested but numba cannot be imported; "
                            "install numba or pass backend='numpy'")
    return str(backend)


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
    except DimensionError as exc:  # a ragged sigma is a bad option value too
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


#: Largest range or start coordinate accepted (m): the solvers square distances, and
#: beyond ~1e150 the squares overflow (a numpy ``LinAlgError`` instead of a fix).
MAX_COORDINATE = 1e100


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
        bad = (D < 0) | (D > MAX_COORDINATE)
    if bad.any():
        where = tuple(int(v) for v in np.argwhere(bad)[0])
        s = where[-1]
        raise DimensionError(
            f"distances: expected ranges in [0, {MAX_COORDINATE:g}] m (NaN = not measured; "
            f"larger values overflow the solver's squares), received {D[where]!r} "
            f"at index {where}, pair {s} = {pairs[s].tolist()}"
            + ("; a slightly negative range (noise near 0 m) can be set to 0, or to NaN to "
               "drop it, before the call" if D[where] < 0 else "")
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
    if np.abs(X0).max(initial=0.0) > MAX_COORDINATE:
        raise DimensionError(
            f"x0: expected coordinates within +-{MAX_COORDINATE:g} m (larger values overflow "
            f"the solver's squares), received {np.abs(X0).max()!r}"
        )
    B = int(np.prod(batch_shape, dtype=np.int64))
    try:
        return np.broadcast_to(X0, (*batch_shape, k, 2)).reshape(B, k, 2).copy()
    except ValueError:
        raise DimensionError(
            f"x0: expected a shape broadcastable to {(*batch_shape, k, 2)}, received "
            f"{X0.shape}"
        ) from None
