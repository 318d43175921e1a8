"""Large-scale systems: the block partition (1)-(3) of the paper.

The global model (1) ``X' = A X + B U, Y = C X`` with ``X = [x_1; ...; x_k]``,
``U = [u_1; ...; u_k]``, ``Y = [y_1; ...; y_k]`` is partitioned (2) into k subsystems

``x_i' = A_ii x_i + B_ii u_i + sum_{j != i} (A_ij x_j + B_ij u_j)``,  ``y_i = C_ii x_i``  (3)

with ``n_i``, ``m_i``, ``p_i`` states, inputs and outputs. A team of robots with no
mechanical coupling is block-diagonal (A_ij = 0, B_ij = 0, section 3.1); the coupling that
cures local unobservability comes later, from ranging (Theorem 1).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation.arrays import as_matrix
from coopdiag.errors import DimensionError
from coopdiag.models.registry import OutputSetName
from coopdiag.models.robot import RobotModel
from coopdiag.models.statespace import LinearModel

__all__ = ["LargeScaleSystem"]

FloatArray = NDArray[np.float64]


def _sizes(v: Sequence[int], name: str) -> tuple[int, ...]:
    if isinstance(v, (str, bytes)) or not isinstance(v, Sequence | np.ndarray):
        raise DimensionError(
            f"{name}: expected a sequence of positive integers, received {type(v).__name__}"
        )
    out = []
    for i, s in enumerate(v):
        if isinstance(s, bool) or not isinstance(s, int | np.integer) or int(s) <= 0:
            raise DimensionError(
                f"{name}[{i}]: expected a positive integer block size, received {s!r}"
            )
        out.append(int(s))
    if not out:
        raise DimensionError(f"{name}: expected at least one subsystem, received none")
    return tuple(out)


def _offsets(sizes: Sequence[int]) -> tuple[int, ...]:
    return (0, *np.cumsum(sizes).tolist())


def _per_robot(v: float | Sequence[float], k: int, name: str) -> list[float]:
    arr = np.atleast_1d(np.asarray(v, dtype=np.float64))
    if arr.ndim != 1 or arr.size not in (1, k):
        raise DimensionError(
            f"{name}: expected a scalar or one value per member ({k}), received shape "
            f"{np.shape(v)}"
        )
    if not np.all(np.isfinite(arr)):
        raise DimensionError(f"{name}: expected finite values, received {arr.tolist()}")
    return [float(x) for x in np.broadcast_to(arr, (k,))]


@dataclass(frozen=True, eq=False)
class LargeScaleSystem:
    """A large-scale system (1) partitioned into k subsystems (2)-(3).

    Parameters
    ----------
    A : array_like, shape (n, n)
        Global state matrix, n = sum(state_sizes).
    B : array_like, shape (n, m)
        Global input matrix, m = sum(input_sizes).
    C : array_like, shape (p, n)
        Global output matrix, p = sum(output_sizes).
    state_sizes, input_sizes, output_sizes : sequence of int
        The block sizes n_i, m_i, p_i of the k subsystems (all positive, same length k).

    Raises
    ------
    DimensionError
        Non-finite matrices, non-positive or non-integer sizes, size lists of different
        lengths, or sizes that do not add up to the matrix dimensions.

    Notes
    -----
    The paper's (3) writes ``y_i = C_ii x_i``; off-diagonal output blocks ``C_ij`` are kept
    in ``C`` (and count in :func:`coopdiag.analysis.global_observability`) but are not part
    of a subsystem: see :meth:`output_coupling`.
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    state_sizes: Sequence[int]
    input_sizes: Sequence[int]
    output_sizes: Sequence[int]

    def __post_init__(self) -> None:
        ns = _sizes(self.state_sizes, "state_sizes")
        ms = _sizes(self.input_sizes, "input_sizes")
        ps = _sizes(self.output_sizes, "output_sizes")
        if not (len(ns) == len(ms) == len(ps)):
            raise DimensionError(
                f"expected state_sizes, input_sizes and output_sizes of the same length (one "
                f"entry per subsystem), received lengths {len(ns)}, {len(ms)}, {len(ps)}"
            )
        A = as_matrix(self.A, "A", square=True)
        n, m, p = sum(ns), sum(ms), sum(ps)
        if A.shape[0] != n:
            raise DimensionError(
                f"A: expected {n} states (sum of state_sizes {list(ns)}), received shape "
                f"{A.shape}"
            )
        B = as_matrix(self.B, "B", rows=n)
        if B.shape[1] != m:
            raise DimensionError(
                f"B: expected {m} columns (sum of input_sizes {list(ms)}), received shape "
                f"{B.shape}"
            )
        C = as_matrix(self.C, "C", cols=n)
        if C.shape[0] != p:
            raise DimensionError(
                f"C: expected {p} rows (sum of output_sizes {list(ps)}), received shape "
                f"{C.shape}"
            )
        for k, v in (("A", A), ("B", B), ("C", C)):
            v.setflags(write=False)
            object.__setattr__(self, k, v)
        object.__setattr__(self, "state_sizes", ns)
        object.__setattr__(self, "input_sizes", ms)
        object.__setattr__(self, "output_sizes", ps)

    # ------------------------------------------------------------------ sizes
    @property
    def n_subsystems(self) -> int:
        """Number of subsystems k."""
        return len(self.state_sizes)

    def _index(self, i: int, name: str = "i") -> int:
        if isinstance(i, bool) or not isinstance(i, int | np.integer):
            raise DimensionError(f"{name}: expected an integer subsystem index, received {i!r}")
        k = self.n_subsystems
        if not 0 <= int(i) < k:
            raise DimensionError(
                f"{name}: expected a subsystem index in 0..{k - 1}, received {i}"
            )
        return int(i)

    def _slices(self, i: int) -> tuple[slice, slice, slice]:
        xs, us, ys = (
            _offsets(self.state_sizes),
            _offsets(self.input_sizes),
            _offsets(self.output_sizes),
        )
        return slice(xs[i], xs[i + 1]), slice(us[i], us[i + 1]), slice(ys[i], ys[i + 1])

    def state_slice(self, i: int) -> slice:
        """Slice of subsystem ``i``'s states in the global state ``X``.

        Parameters
        ----------
        i : int
            Subsystem index (0-based).

        Returns
        -------
        slice
        """
        return self._slices(self._index(i))[0]

    # ------------------------------------------------------------------ blocks
    def subsystem(self, i: int) -> LinearModel:
        """Subsystem (3) ``(A_ii, B_ii, C_ii)`` of block ``i``, interactions left out.

        Parameters
        ----------
        i : int
            Subsystem index (0-based).

        Returns
        -------
        LinearModel
            Continuous-time model of x_i with its own inputs and outputs.

        Raises
        ------
        DimensionError
            If ``i`` is not a valid index.
        """
        sx, su, sy = self._slices(self._index(i))
        return LinearModel(self.A[sx, sx], self.B[sx, su], self.C[sy, sx])

    def interaction(self, i: int, j: int) -> tuple[FloatArray, FloatArray]:
        """Interaction blocks ``(A_ij, B_ij)`` of (3): how x_j and u_j drive x_i.

        Parameters
        ----------
        i, j : int
            Distinct subsystem indices (0-based).

        Returns
        -------
        A_ij : ndarray, shape (n_i, n_j)
        B_ij : ndarray, shape (n_i, m_j)

        Raises
        ------
        DimensionError
            Invalid indices, or ``i == j`` (the diagonal blocks are :meth:`subsystem`).
        """
        ii, jj = self._index(i, "i"), self._index(j, "j")
        if ii == jj:
            raise DimensionError(
                f"interaction: expected two different subsystems, received i = j = {ii}; "
                "use subsystem(i) for the diagonal blocks"
            )
        sxi, _, _ = self._slices(ii)
        sxj, suj, _ = self._slices(jj)
        return self.A[sxi, sxj].copy(), self.B[sxi, suj].copy()

    def output_coupling(self, i: int, j: int) -> FloatArray:
        """Output block ``C_ij`` (how x_j appears in y_i); zero in the paper's (3).

        Parameters
        ----------
        i, j : int
            Subsystem indices (0-based; ``i == j`` gives C_ii).

        Returns
        -------
        ndarray, shape (p_i, n_j)
        """
        ii, jj = self._index(i, "i"), self._index(j, "j")
        _, _, syi = self._slices(ii)
        sxj, _, _ = self._slices(jj)
        return self.C[syi, sxj].copy()

    @property
    def is_decoupled(self) -> bool:
        """True when every off-diagonal block of A, B and C is exactly zero."""
        k = self.n_subsystems
        for i in range(k):
            for j in range(k):
                if i == j:
                    continue
                Aij, Bij = self.interaction(i, j)
                if np.any(Aij) or np.any(Bij) or np.any(self.output_coupling(i, j)):
                    return False
        return True

    # ------------------------------------------------------------------ stacking
    @classmethod
    def from_team(
        cls,
        models: Sequence[LinearModel | RobotModel],
        *,
        phi: float | Sequence[float] = 0.0,
        phidot: float | Sequence[float] = 0.0,
        outputs: OutputSetName | ArrayLike = "paper",
    ) -> LargeScaleSystem:
        """Stack independent members into one block-diagonal large-scale system.

        Members are :class:`LinearModel` objects or robots (``Omni3``, ``Unicycle``, any
        model with ``A(phidot)``, ``B(phi)``, ``C_paper``, ``C_full``). A robot is frozen
        at an operating point of its scheduling variables with
        :meth:`LinearModel.from_robot`: ``A(phidot_i)``, ``B(phi_i)`` and the output map
        ``outputs``. The result has A_ij = 0, B_ij = 0, C_ij = 0 (no mechanical coupling,
        section 3.1).

        Parameters
        ----------
        models : sequence of LinearModel or robot
            The members, in subsystem order; at least one.
        phi, phidot : float or sequence of float
            Operating point of the robots (one value for all, or one per member; ignored
            for LinearModel members).
        outputs : {"paper", "augmented", "full"} or array_like
            Output map of the robots: an output set of
            :data:`coopdiag.models.registry.OUTPUT_SETS` or a matrix (see
            :meth:`LinearModel.from_robot`).

        Returns
        -------
        LargeScaleSystem

        Raises
        ------
        DimensionError
            Empty team, a member that is neither a LinearModel nor a robot, a discrete-time
            member, or operating points of the wrong length.
        ArgumentError
            An unknown ``outputs`` name.
        """
        members = list(models)
        k = len(members)
        if k == 0:
            raise DimensionError("models: expected at least one member, received none")
        phis = _per_robot(phi, k, "phi")
        ws = _per_robot(phidot, k, "phidot")
        lms: list[LinearModel] = []
        for idx, mdl in enumerate(members):
            if isinstance(mdl, LinearModel):
                if mdl.is_discrete:
                    raise DimensionError(
                        f"models[{idx}]: expected a continuous-time model, received one with "
                        f"dt={mdl.dt}; discretize the stacked system instead"
                    )
                lms.append(mdl)
            elif callable(getattr(mdl, "A", None)) and callable(getattr(mdl, "B", None)):
                lms.append(
                    LinearModel.from_robot(mdl, phi=phis[idx], phidot=ws[idx], outputs=outputs)
                )
            else:
                raise DimensionError(
                    f"models[{idx}]: expected a LinearModel or a robot model (with A(phidot), "
                    f"B(phi)), received {type(mdl).__name__}"
                )
        A = scipy.linalg.block_diag(*[m.A for m in lms])
        B = scipy.linalg.block_diag(*[m.B for m in lms])
        C = scipy.linalg.block_diag(*[m.C for m in lms])
        return cls(
            A,
            B,
            C,
            tuple(m.n_states for m in lms),
            tuple(m.n_inputs for m in lms),
            tuple(m.n_outputs for m in lms),
        )

    def __repr__(self) -> str:
        return (
            f"LargeScaleSystem(k={self.n_subsystems}, state_sizes={list(self.state_sizes)}, "
            f"input_sizes={list(self.input_sizes)}, output_sizes={list(self.output_sizes)})"
        )
