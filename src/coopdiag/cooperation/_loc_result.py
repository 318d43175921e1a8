"""The result of a batch of localization problems (:func:`coopdiag.localize`)."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coopdiag.cooperation import integrity
from coopdiag.cooperation.solvers import SOLVERS

__all__ = ["LocalizationResult", "assemble_localization_result", "concatenate_results"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class LocalizationResult:
    """Solution of a batch of localization problems (see :func:`localize`).

    The per-robot and per-problem outcomes are ``status`` / ``robot_message`` and
    ``problem_status`` / ``message`` (scipy's ``status`` + ``message``); ``trusted`` and
    ``converged`` are properties derived from them.

    Attributes
    ----------
    positions : ndarray, shape (..., k, 2)
        Robot positions; NaN rows for unlocalizable robots.
    covariance : ndarray, shape (..., 2k, 2k), or None
        ``(J^T W J)^{-1}`` at the solution over the measured equations, ``W`` the solve's
        weights ``(sigma_ref / sigma_s)^2`` with ``sigma_ref = min sigma`` (1 without sigma
        or with one sigma for every pair), i.e. the covariance per unit ``sigma_ref^2``
        (multiply by ``sigma_ref^2`` for m^2; by sigma^2 for a scalar sigma; the inverse
        Fisher information, docs/paper-notes.md L15). Rows/columns of unlocalizable robots
        are NaN. None when not computed (``covariance=False``, or the sparse path by
        default: it is dense).
    iterations : ndarray of int, shape (...)
        Iterations used by each problem.
    tolerance_met : ndarray of bool, shape (...)
        The solver met its tolerance (whether or not some robot is unlocalizable): when
        False, no position of that problem can be trusted.
    residual_rms : ndarray, shape (...)
        RMS of the range residuals over the measured equations at the solution (metres).
    unlocalizable : ndarray of bool, shape (..., k)
        Robots whose position the measurements do not determine.
    ambiguous : ndarray of bool, shape (..., k)
        Robots with a structural mirror-image ambiguity (exactly 2 distinct measured
        partners). The data-driven tests (near-collinear partners or anchors, groups,
        dilution of precision) are in ``status`` (code 3).
    method : str
        Solver used.
    solver : str
        ``"dense"``, ``"sparse"`` or ``"iterative"``.
    status : ndarray of int8, shape (..., k)
        Integrity status of each robot: 0 ok, 1 not_converged, 2 inconsistent,
        3 ambiguous, 4 unlocalizable (table and tests:
        :mod:`coopdiag.cooperation.integrity`; names in
        :data:`~coopdiag.cooperation.integrity.STATUS_NAMES`).
    problem_status : ndarray of int8, shape (...)
        The most severe status of the problem's robots.
    recovered : ndarray of bool, shape (...)
        The solve failed a check and a restart (flipped or trilateration start) found a
        lower cost, which is the reported solution.
    chi2 : ndarray, shape (...)
        Weighted residual sum ``sum_s r_s^2 / sigma_s^2`` (NaN without sigma).
    dof : ndarray of int, shape (...)
        Degrees of freedom of the consistency test (measured equations - 2 * localizable
        robots).
    chi2_threshold : ndarray, shape (...)
        ``chi2.ppf(1 - false_alarm, dof)`` (NaN without sigma or when ``dof <= 0``).
    flip_gap : ndarray, shape (..., k)
        Cost increase of the robot's refined mirror image (chi-square units; without sigma
        in units of the residual variance); +inf when the flip refines back onto the
        solution.
    dop : ndarray, shape (..., k)
        Position standard deviation per unit range noise (dilution of precision), from the
        unweighted ``J^T J`` (unit noise on every measured range: geometric, also with a
        per-pair sigma, where the checks bound the standard deviation by
        ``max(sigma) * dop``; the weighted one is in ``covariance``).
    cg_iterations : ndarray of int, shape (...), or None
        Conjugate-gradient iterations of each problem (all Gauss–Newton iterations
        together; ``solver="iterative"`` only, else None).
    """

    positions: FloatArray
    covariance: FloatArray | None = field(repr=False)
    iterations: NDArray[np.int_]
    tolerance_met: BoolArray
    residual_rms: FloatArray
    unlocalizable: BoolArray
    ambiguous: BoolArray
    method: str
    solver: str
    status: NDArray[np.int8]
    problem_status: NDArray[np.int8]
    recovered: BoolArray
    chi2: FloatArray
    dof: NDArray[np.int_]
    chi2_threshold: FloatArray
    flip_gap: FloatArray
    dop: FloatArray
    cg_iterations: NDArray[np.int_] | None = None

    @property
    def converged(self) -> BoolArray:
        """The solver met its tolerance *and* every robot is localizable, shape (...).

        Derived: ``tolerance_met & ~unlocalizable.any(axis=-1)``; the outcome of each
        robot's checks is ``status`` / ``robot_message``, of each problem
        ``problem_status`` / ``message``.
        """
        return np.asarray(self.tolerance_met & ~self.unlocalizable.any(axis=-1))

    @property
    def trusted(self) -> BoolArray:
        """The robot's position passed every check, shape (..., k): ``status == 0``.

        Without ``sigma`` the
        range noise is estimated from a batch of at least
        :data:`~coopdiag.cooperation.integrity.POOL_MIN` problems with redundancy (median
        of their residual variances: the problems must share one noise level) and the
        consistency test runs at that estimate; in a smaller batch there is no consistency
        test (``chi2`` is NaN) and ``trusted`` rests on the flip and DOP checks alone: it
        does not catch a wrong local minimum or an outlier (pass ``sigma``). With
        ``loss="huber"`` the chi-square test runs on the inliers (residual within
        ``sqrt(chi2.ppf(1 - false_alarm, 1)) sigma``, 3.29 sigma at 1e-3): the outliers the
        robust loss down-weights are left out of the test and of ``dof``; a robot that the
        inliers leave undetermined is inconsistent, one they leave mirrored, or whose
        excluded range another choice of outlier explains as well, is ambiguous
        (:mod:`coopdiag.cooperation.exclusion`, docs/paper-notes.md L24).
        """
        return np.asarray(self.status == integrity.OK)

    @property
    def message(self) -> NDArray[np.str_]:
        """Message of each problem's status, shape (...)."""
        return integrity.messages(self.problem_status)

    @property
    def robot_message(self) -> NDArray[np.str_]:
        """Message of each robot's status, shape (..., k)."""
        return integrity.messages(self.status)

    def unlocalizable_robots(self) -> list[int]:
        """Indices of robots unlocalizable in at least one problem of the batch.

        Returns
        -------
        list of int
        """
        flat = self.unlocalizable.reshape(-1, self.unlocalizable.shape[-1])
        return [int(r) for r in np.flatnonzero(flat.any(axis=0))]


def assemble_localization_result(
    out: dict[str, Any], recovered: BoolArray, batch_shape: tuple[int, ...], method: str,
    solver: str, k: int,
) -> LocalizationResult:
    """The result from the flat batch's arrays ``out`` (reshaped to ``batch_shape``)."""
    chk: integrity.Integrity = out["checks"]
    cov = out["covariance"]
    status = chk.status
    return LocalizationResult(
        positions=out["positions"].reshape(*batch_shape, k, 2),
        covariance=None if cov is None else cov.reshape(*batch_shape, 2 * k, 2 * k),
        iterations=out["iterations"].reshape(batch_shape),
        tolerance_met=out["tolerance_met"].reshape(batch_shape),
        residual_rms=out["residual_rms"].reshape(batch_shape),
        unlocalizable=out["unlocalizable"].reshape(*batch_shape, k),
        ambiguous=out["ambiguous"].reshape(*batch_shape, k),
        method=method,
        solver=solver,
        cg_iterations=out["cg"].reshape(batch_shape) if SOLVERS[solver].counts_cg else None,
        status=status.reshape(*batch_shape, k),
        problem_status=integrity.problem_status(status).reshape(batch_shape),
        recovered=recovered.reshape(batch_shape),
        chi2=chk.chi2.reshape(batch_shape),
        dof=chk.dof.reshape(batch_shape),
        chi2_threshold=chk.chi2_threshold.reshape(batch_shape),
        flip_gap=chk.flip_gap.reshape(*batch_shape, k),
        dop=chk.dop.reshape(*batch_shape, k),
    )


def concatenate_results(
    parts: list[LocalizationResult], batch_shape: tuple[int, ...]
) -> LocalizationResult:
    """The results of consecutive flat chunks of a batch as one of ``batch_shape``.

    ``parts`` are the results of ``(n_i,)`` batches, in order, ``sum n_i = prod
    batch_shape``; every array field is concatenated and reshaped, the names are the
    first part's.
    """
    values: dict[str, Any] = {}
    for f in fields(LocalizationResult):
        first = getattr(parts[0], f.name)
        if isinstance(first, np.ndarray):
            joined = np.concatenate([getattr(p, f.name) for p in parts])
            values[f.name] = joined.reshape(*batch_shape, *joined.shape[1:])
        else:
            values[f.name] = first
    return LocalizationResult(**values)
