"""Linear state-space models: ``x' = A x + B u + Dx d + Fx f``, ``y = C x``.

:class:`LinearModel` is the frozen container every analysis and design function works on:
the model (1) of the paper, or one subsystem (3)-(4) of it, with optional disturbance
(``Dx``, the paper's K_i for d) and fault (``Fx``) input matrices. It is continuous-time
when ``dt is None`` and discrete-time (sample time ``dt``) otherwise.

:func:`as_abc` and :func:`as_ac` normalize the ``(A, B, C)`` arguments of public functions,
so that each of them also accepts a python-control ``StateSpace`` (or a
:class:`LinearModel`) in place of ``A``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation.arrays import as_matrix, as_vector
from coopdiag.errors import ArgumentError, DimensionError
from coopdiag.models.registry import OutputSetName, select_outputs
from coopdiag.models.robot import RobotModel

__all__ = ["LinearModel", "as_abc", "as_ac"]

FloatArray = NDArray[np.float64]


def _reject_transfer_function(obj: Any, who: str) -> None:
    """A transfer function has no state: say so, and how to convert."""
    if type(obj).__name__ == "TransferFunction" or (hasattr(obj, "num") and hasattr(obj, "den")):
        raise DimensionError(
            f"{who}: received a transfer function; a state-space model is needed (states "
            "define observability). Convert it first, e.g. control.ss(tf), and pass that"
        )


def _is_system(obj: object) -> bool:
    """True for a python-control ``StateSpace`` or a :class:`LinearModel` (duck-typed)."""
    if isinstance(obj, LinearModel):
        return True
    if isinstance(obj, (np.ndarray, list, tuple, str, bytes, int, float)):
        return False
    return all(hasattr(obj, k) for k in ("A", "B", "C")) and not callable(obj.A)  # type: ignore[attr-defined]


def _system_abc(sys: Any, name: str) -> tuple[FloatArray, FloatArray, FloatArray]:
    A = as_matrix(sys.A, f"{name}.A", square=True)
    n = A.shape[0]
    B = as_matrix(sys.B, f"{name}.B", rows=n)
    C = as_matrix(sys.C, f"{name}.C", cols=n)
    return A, B, C


def as_abc(
    A_or_sys: ArrayLike | Any,
    B: ArrayLike | None = None,
    C: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Normalize ``(A, B, C)`` given as matrices or as one state-space object.

    Parameters
    ----------
    A_or_sys : array_like or control.StateSpace or LinearModel
        The state matrix (n, n), or a system object with attributes ``A``, ``B``, ``C``
        (then ``B`` and ``C`` must be omitted). A feedthrough ``D`` of the object is ignored:
        nothing that takes ``(A, B, C)`` depends on it.
    B : array_like, optional
        Input matrix (n, m); required when ``A_or_sys`` is a matrix (``np.zeros((n, 0))``
        for a system without inputs).
    C : array_like, optional
        Output matrix (p, n); required when ``A_or_sys`` is a matrix.

    Returns
    -------
    A, B, C : ndarray
        Validated float64 copies, shapes (n, n), (n, m), (p, n).

    Raises
    ------
    DimensionError
        Non-square ``A``, mismatched shapes, non-finite entries, a missing matrix, or a
        system object together with explicit ``B``/``C``.
    """
    if _is_system(A_or_sys):
        if B is not None or C is not None:
            raise DimensionError(
                "as_abc: received a state-space object and explicit B/C; pass either the "
                "object alone or the three matrices A, B, C"
            )
        return _system_abc(A_or_sys, "sys")
    _reject_transfer_function(A_or_sys, "as_abc")
    if B is None or C is None:
        missing = [k for k, v in (("B", B), ("C", C)) if v is None]
        raise DimensionError(
            f"as_abc: expected matrices A, B, C (or one state-space object), received A "
            f"without {' and '.join(missing)}"
        )
    Am = as_matrix(A_or_sys, "A", square=True)
    n = Am.shape[0]
    # a system without inputs: B of shape (n, 0) (as control.StateSpace takes it)
    Bm = np.zeros((n, 0)) if np.shape(B) == (n, 0) else as_matrix(B, "B", rows=n)
    return Am, Bm, as_matrix(C, "C", cols=n)


def as_ac(A_or_sys: ArrayLike | Any, C: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
    """Normalize ``(A, C)`` given as matrices or as one state-space object.

    Parameters
    ----------
    A_or_sys : array_like or control.StateSpace or LinearModel
        The state matrix (n, n), or a system object (then ``C`` must be omitted).
    C : array_like, optional
        Output matrix (p, n); required when ``A_or_sys`` is a matrix.

    Returns
    -------
    A, C : ndarray
        Validated float64 copies, shapes (n, n) and (p, n).

    Raises
    ------
    DimensionError
        As :func:`as_abc`.
    """
    if _is_system(A_or_sys):
        if C is not None:
            raise DimensionError(
                "A, C: received a state-space object and an explicit C; pass either the "
                "object alone or the matrices A, C"
            )
        A, _, Cm = _system_abc(A_or_sys, "sys")
        return A, Cm
    _reject_transfer_function(A_or_sys, "as_ac")
    if C is None:
        raise DimensionError(
            "A, C: expected matrices A and C (or one state-space object), received A only"
        )
    Am = as_matrix(A_or_sys, "A", square=True)
    return Am, as_matrix(C, "C", cols=Am.shape[0])


def _frozen(a: FloatArray) -> FloatArray:
    a.setflags(write=False)
    return a


def _check_dt(dt: object, name: str = "dt") -> float:
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating, np.integer)):
        raise ArgumentError(
            f"{name}: expected a positive finite sample time in seconds, received {dt!r}"
        )
    v = float(dt)
    if not (np.isfinite(v) and v > 0):
        raise ArgumentError(
            f"{name}: expected a positive finite sample time in seconds, received {dt!r}"
        )
    return v


@dataclass(frozen=True, eq=False)
class LinearModel:
    """A linear state-space model ``x' = A x + B u + Dx d + Fx f``, ``y = C x``.

    Continuous-time (``x'`` = dx/dt) when ``dt is None``, discrete-time
    (``x'`` = x[k+1]) with sample time ``dt`` otherwise. The matrices are validated,
    converted to float64 and made read-only.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix (the paper's A of (1), or A_ii of a subsystem (3)).
    B : array_like, shape (n, m)
        Control-input matrix.
    C : array_like, shape (p, n)
        Output matrix.
    Dx : array_like, shape (n, q), optional
        Disturbance (unknown-input) matrix.
    Fx : array_like, shape (n, nf), optional
        Fault matrix.
    dt : float, optional
        Sample time (s) of a discrete-time model; None (default) for continuous time.

    Raises
    ------
    DimensionError
        Non-square ``A``, a row/column count that does not match ``n``, non-finite
        entries, or a non-positive ``dt``.
    ArgumentError
        A non-positive ``dt``.
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    Dx: FloatArray | None = None
    Fx: FloatArray | None = None
    dt: float | None = field(default=None)

    def __post_init__(self) -> None:
        A = as_matrix(self.A, "A", square=True)
        n = A.shape[0]
        object.__setattr__(self, "A", _frozen(A))
        object.__setattr__(self, "B", _frozen(as_matrix(self.B, "B", rows=n)))
        object.__setattr__(self, "C", _frozen(as_matrix(self.C, "C", cols=n)))
        for k in ("Dx", "Fx"):
            v = getattr(self, k)
            if v is not None:
                object.__setattr__(self, k, _frozen(as_matrix(v, k, rows=n)))
        if self.dt is not None:
            object.__setattr__(self, "dt", _check_dt(self.dt))

    # ------------------------------------------------------------------ sizes
    @property
    def n_states(self) -> int:
        """Number of states n."""
        return int(self.A.shape[0])

    @property
    def n_inputs(self) -> int:
        """Number of control inputs m."""
        return int(self.B.shape[1])

    @property
    def n_outputs(self) -> int:
        """Number of outputs p."""
        return int(self.C.shape[0])

    @property
    def n_disturbances(self) -> int:
        """Number of disturbance inputs q (0 without ``Dx``)."""
        return 0 if self.Dx is None else int(self.Dx.shape[1])

    @property
    def n_faults(self) -> int:
        """Number of fault inputs (0 without ``Fx``)."""
        return 0 if self.Fx is None else int(self.Fx.shape[1])

    @property
    def is_discrete(self) -> bool:
        """True for a discrete-time model (``dt`` set)."""
        return self.dt is not None

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_control(
        cls,
        sys: Any,
        *,
        Dx: ArrayLike | None = None,
        Fx: ArrayLike | None = None,
    ) -> LinearModel:
        """Build a model from a python-control ``StateSpace``.

        Parameters
        ----------
        sys : control.StateSpace
            The system. Its ``dt`` maps as: 0 or None -> continuous; a positive number ->
            discrete with that sample time. Its feedthrough ``D`` must be zero
            (:class:`LinearModel` has none).
        Dx, Fx : array_like, optional
            Disturbance and fault matrices to attach.

        Returns
        -------
        LinearModel

        Raises
        ------
        DimensionError
            If ``sys`` has no A, B, C, a non-zero D, or an unspecified discrete time base
            (``dt=True``).
        """
        if not _is_system(sys):
            raise DimensionError(
                f"sys: expected a control.StateSpace (with A, B, C), received "
                f"{type(sys).__name__}"
            )
        A, B, C = _system_abc(sys, "sys")
        D = getattr(sys, "D", None)
        if D is not None and np.size(D) and np.any(np.asarray(D, dtype=float) != 0):
            raise DimensionError(
                "sys.D: expected a zero feedthrough (LinearModel has no D), received a "
                "non-zero D; model the feedthrough outside or drop it"
            )
        dt_raw = getattr(sys, "dt", 0)
        if dt_raw is True:
            raise DimensionError(
                "sys.dt: received True (discrete, sample time unspecified); expected 0 for "
                "continuous time or a positive sample time"
            )
        dt = None if dt_raw is None or dt_raw == 0 else _check_dt(dt_raw, "sys.dt")
        Dm = None if Dx is None else as_matrix(Dx, "Dx", rows=A.shape[0])
        Fm = None if Fx is None else as_matrix(Fx, "Fx", rows=A.shape[0])
        return cls(A, B, C, Dx=Dm, Fx=Fm, dt=dt)

    @classmethod
    def from_robot(
        cls,
        robot: RobotModel,
        *,
        phi: float = 0.0,
        phidot: float = 0.0,
        outputs: OutputSetName | ArrayLike = "paper",
    ) -> LinearModel:
        """Freeze a robot's LPV model at an operating point of its scheduling variables.

        The robots are exactly LPV (``x' = A(phidot) x + B(phi) u``); fixing ``phi`` and
        ``phidot`` gives the LTI model valid at that operating point (a frozen-parameter
        model, not a Jacobian linearization). ``Fx = B(phi)`` (actuator faults enter like
        the inputs) and ``Dx`` is the robot's disturbance matrix.

        Parameters
        ----------
        robot : Omni3 or Unicycle (any :class:`RobotModel`)
            The robot model.
        phi : float
            Heading (rad) at which ``B`` is frozen.
        phidot : float
            Angular rate (rad/s) at which ``A`` is frozen.
        outputs : {"paper", "augmented", "full"} or array_like
            An output set of :data:`coopdiag.models.registry.OUTPUT_SETS` (one meaning
            everywhere, :func:`~coopdiag.models.registry.output_matrix`): ``"paper"``: the
            robot's ``C_paper``; ``"augmented"``: the positions + ``C_paper``'s states;
            ``"full"``: ``C_full``; or an explicit output matrix (p, n).

        Returns
        -------
        LinearModel
            Continuous-time.

        Raises
        ------
        DimensionError
            A wrongly shaped ``outputs`` matrix, non-finite ``phi``/``phidot``.
        ArgumentError
            An unknown ``outputs`` name.
        """
        ph = float(as_vector(phi, "phi", size=1)[0])
        w = float(as_vector(phidot, "phidot", size=1)[0])
        C = select_outputs(robot, outputs)
        Bm = robot.B(ph)
        return cls(robot.A(w), Bm, C, Dx=robot.Dx, Fx=Bm)

    # ------------------------------------------------------------------ conversions
    def discretize(self, dt: float) -> LinearModel:
        """Exact zero-order-hold discretization with sample time ``dt``.

        All inputs (u, d and f) are held constant over a sample. With
        ``G = [B Dx Fx]``, ``expm([[A, G], [0, 0]] dt) = [[Ad, Gd], [0, I]]``, so
        ``Ad = expm(A dt)`` and ``Gd = int_0^dt expm(A s) ds G``, exactly (up to the
        accuracy of the matrix exponential), also for singular ``A``.

        Parameters
        ----------
        dt : float
            Sample time (s), positive.

        Returns
        -------
        LinearModel
            Discrete-time model with the same ``C``.

        Raises
        ------
        DimensionError
            If the model is already discrete or ``dt`` is not a positive finite number.
        ArgumentError
            ``dt`` not a positive finite number.
        """
        h = _check_dt(dt)
        if self.is_discrete:
            raise DimensionError(
                f"discretize: expected a continuous-time model, received one with dt={self.dt}"
            )
        n = self.n_states
        blocks = [self.B] + [m for m in (self.Dx, self.Fx) if m is not None]
        G = np.hstack(blocks)
        k = G.shape[1]
        M = np.zeros((n + k, n + k))
        M[:n, :n] = self.A
        M[:n, n:] = G
        E = scipy.linalg.expm(M * h)
        Ad = E[:n, :n]
        Gd = E[:n, n:]
        m = self.n_inputs
        Bd = Gd[:, :m]
        col = m
        Dd = Fd = None
        if self.Dx is not None:
            Dd = Gd[:, col : col + self.n_disturbances]
            col += self.n_disturbances
        if self.Fx is not None:
            Fd = Gd[:, col : col + self.n_faults]
        return LinearModel(Ad, Bd, self.C.copy(), Dx=Dd, Fx=Fd, dt=h)

    def to_control(self) -> Any:
        """Return the ``(A, B, C, 0)`` part as a python-control ``StateSpace``.

        Returns
        -------
        control.StateSpace
            With ``dt = 0`` (continuous) or this model's ``dt``.
        """
        import control  # interop only; imported lazily

        D = np.zeros((self.n_outputs, self.n_inputs))
        return control.ss(self.A, self.B, self.C, D, 0 if self.dt is None else self.dt)

    def __repr__(self) -> str:
        kind = "continuous" if self.dt is None else f"discrete, dt={self.dt}"
        return (
            f"LinearModel(n={self.n_states}, m={self.n_inputs}, p={self.n_outputs}, "
            f"q={self.n_disturbances}, faults={self.n_faults}, {kind})"
        )
