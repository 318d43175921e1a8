"""The observable/unobservable (Kalman) decomposition, observable coordinates first.

Built from the observability staircase of
:func:`coopdiag.analysis.observability.observability` (section 3, (5)-(8), Remark 1);
importable from :mod:`coopdiag.analysis.observability` too.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag.analysis._obs_report import (
    _EPS,
    ObservabilityReport,
    _check_tol,
    _decide,
    _Piece,
    _report,
    _ro,
)
from coopdiag.errors import DimensionError
from coopdiag.models.statespace import LinearModel, as_abc

__all__ = ["KalmanDecomposition", "kalman_decomposition"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class KalmanDecomposition:
    """Observable/unobservable (Kalman) decomposition, observable coordinates first.

    With ``x = T z`` (T orthogonal, so ``z = T^T x``), ``A = T^T A_x T``,
    ``B = T^T B_x``, ``C = C_x T`` and r = ``n_observable``:

    ``A = [[A11, 0], [A21, A22]]``, ``C = [C1, 0]``, ``(A11, C1)`` observable — the
    paper's (5)-(8) with the rows permuted as Remark 1 asks.

    Attributes
    ----------
    T : ndarray, shape (n, n)
        Orthogonal change of basis, ``x = T z``.
    A, B, C : ndarray
        The model in z coordinates. The blocks ``A[:r, r:]`` and ``C[:, r:]`` are set to
        exactly zero; their values before that are in ``coupling_residual``.
    n_observable : int
        r, the dimension of the observable subspace (``report.rank``).
    permutation : tuple of int or None
        When the unobservable subspace is spanned by coordinate axes, T is the permutation
        matrix with ``z = x[permutation]`` (original order kept within each part; e.g.
        ``(2, 3, 4, 5, 0, 1)`` for the paper's robot); otherwise None (T from the
        staircase).
    coupling_residual : float
        ``max(|A[:r, r:]|, |C[:, r:]|)`` computed before zeroing (rounding level).
    report : ObservabilityReport
        The observability analysis the decomposition was built from.
    """

    T: FloatArray
    A: FloatArray
    B: FloatArray
    C: FloatArray
    n_observable: int
    permutation: tuple[int, ...] | None
    coupling_residual: float
    report: ObservabilityReport

    @property
    def n(self) -> int:
        """Number of states."""
        return int(self.A.shape[0])

    @property
    def A11(self) -> FloatArray:
        """Observable block (r, r)."""
        return self.A[: self.n_observable, : self.n_observable]

    @property
    def A21(self) -> FloatArray:
        """Coupling of the observable into the unobservable part (n - r, r)."""
        return self.A[self.n_observable :, : self.n_observable]

    @property
    def A22(self) -> FloatArray:
        """Unobservable block (n - r, n - r); its eigenvalues are the unobservable modes."""
        return self.A[self.n_observable :, self.n_observable :]

    @property
    def B1(self) -> FloatArray:
        """Input matrix of the observable part (r, m)."""
        return self.B[: self.n_observable]

    @property
    def B2(self) -> FloatArray:
        """Input matrix of the unobservable part (n - r, m)."""
        return self.B[self.n_observable :]

    @property
    def C1(self) -> FloatArray:
        """Output matrix of the observable part (p, r)."""
        return self.C[:, : self.n_observable]

    def observable_part(self) -> LinearModel:
        """The observable subsystem ``(A11, B1, C1)`` (the paper's (S_i1), (7)).

        Returns
        -------
        LinearModel
            Continuous-time; same input/output behaviour as the original model.

        Raises
        ------
        DimensionError
            If nothing is observable (r = 0).
        """
        if self.n_observable == 0:
            raise DimensionError(
                "observable_part: the observable subspace is empty (rank O = 0); nothing to "
                "return"
            )
        return LinearModel(self.A11.copy(), self.B1.copy(), self.C1.copy())


def _component_permutation(pieces: Sequence[_Piece], n: int) -> tuple[int, ...] | None:
    """Permutation (observable axes first) if every component's ker O is axis-spanned."""
    unobs: list[int] = []
    for pc in pieces:
        st, S = pc.stair, pc.states
        N = st.Q[:, st.rank :]
        if N.shape[1] == 0:
            continue
        diag = np.sum(N * N, axis=1)  # diagonal of the projector N N^T
        ax = np.flatnonzero(diag > 0.5)
        if ax.size != N.shape[1]:
            return None
        E = np.zeros((S.size, S.size))
        E[ax, ax] = 1.0
        if float(np.max(np.abs(N @ N.T - E))) > 100.0 * S.size * _EPS:
            return None
        unobs.extend(int(i) for i in S[ax])
    u = set(unobs)
    obs = [i for i in range(n) if i not in u]
    return (*obs, *sorted(unobs))


def kalman_decomposition(
    A: ArrayLike | Any,
    B: ArrayLike | None = None,
    C: ArrayLike | None = None,
    tol: float | None = None,
    *,
    prefer_permutation: bool = True,
) -> KalmanDecomposition:
    """Observable/unobservable decomposition with the observable coordinates first.

    T is the orthogonal transform of the observability staircase that
    :func:`observability` decides the rank with (per decoupled component, the components'
    observable columns first): its first r columns span the observable subspace (row
    space of O), the last ``n - r`` the unobservable one ``ker O``. ``ker O`` is
    A-invariant and inside ``ker C``, hence ``A[:r, r:] = 0`` and ``C[:, r:] = 0``, and
    ``eig(A22)`` are the report's unobservable modes. The staircase runs without
    balancing (so that T stays orthogonal): it agrees with ``observability(A, C, tol)``,
    not necessarily with ``observability(..., balance=True)`` on badly scaled models;
    when the two differ (default tolerance) ``report.reliable`` is False and an
    :class:`~coopdiag.errors.ObservabilityWarning` names both ranks.

    Parameters
    ----------
    A : array_like, shape (n, n), or control.StateSpace or LinearModel
        State matrix, or a system (then ``B`` and ``C`` are omitted).
    B : array_like, shape (n, m), optional
        Input matrix: required with matrices (``np.zeros((n, 0))`` for a system without
        inputs), omitted with a system.
    C : array_like, shape (p, n), optional
        Output matrix: required with matrices, omitted with a system.
    tol : float, optional
        Staircase tolerance, as in :func:`~coopdiag.analysis.observability.observability`.
    prefer_permutation : bool
        If the unobservable subspace is spanned by coordinate axes (to ``100 n eps``), use
        the permutation matrix of Remark 1 for T, so that z keeps the physical states
        (default True).

    Returns
    -------
    KalmanDecomposition

    Raises
    ------
    DimensionError
        Bad shapes, non-finite entries, or a bad ``tol``.
    """
    Am, Bm, Cm = as_abc(A, B, C)
    n = Am.shape[0]
    t = _check_tol(tol)
    pieces = _decide(Am, Cm, t, False)
    rep = _report(pieces, n, t, False, Am, Cm)
    r = rep.rank
    # Built component by component from each staircase (no dense n x n products): the
    # components are decoupled, so T is block structured and so are T^T A T and C T.
    perm = _component_permutation(pieces, n) if prefer_permutation else None
    # z position of each state axis in the permutation case (Remark 1's global order)
    newpos = np.argsort(np.asarray(perm, dtype=np.int64)) if perm is not None else None
    Az = np.zeros((n, n))
    Cz = np.zeros(Cm.shape)  # calloc: untouched pages stay free
    Bz = np.zeros(Bm.shape)
    T = np.zeros((n, n))
    o, u = 0, r
    resid = 0.0
    for pc in pieces:
        st, S = pc.stair, pc.states
        k = st.rank
        m = S.size - k
        if newpos is not None:
            # within the component: observable axes first, each part in original order
            mask = np.abs(st.Q[:, k:]).sum(axis=1) > 0.5 if m else np.zeros(S.size, bool)
            loc = np.concatenate([np.flatnonzero(~mask), np.flatnonzero(mask)])
            Qc = np.eye(S.size)[:, loc]
            pos = newpos[S[loc]]
        else:
            Qc = st.Q
            pos = np.concatenate([np.arange(o, o + k), np.arange(u, u + m)]).astype(np.int64)
        T[np.ix_(S, pos)] = Qc
        Ac = Qc.T @ Am[np.ix_(S, S)] @ Qc
        rows = pc.rows
        Cc = Cm[np.ix_(rows, S)] @ Qc
        if m:
            resid = max(resid, float(np.max(np.abs(Ac[:k, k:]), initial=0.0)))
            resid = max(resid, float(np.max(np.abs(Cc[:, k:]), initial=0.0)))
            Ac[:k, k:] = 0.0
            Cc[:, k:] = 0.0
        Az[np.ix_(pos, pos)] = Ac
        Cz[np.ix_(rows, pos)] = Cc
        Bz[pos] = Qc.T @ Bm[S]
        o, u = o + k, u + m
    return KalmanDecomposition(
        T=_ro(T),
        A=_ro(Az),
        B=_ro(Bz),
        C=_ro(Cz),
        n_observable=r,
        permutation=perm,
        coupling_residual=resid,
        report=rep,
    )
