"""What every robot model shares: the interface and the exact LPV form.

A robot of coopdiag has the state ``[xQ, yQ, phi, xQ_dot, yQ_dot, phi_dot]`` and is exactly
linear-parameter-varying,

``x_dot = A(phi_dot) x + B(phi) u``, ``A(phi_dot) = A0 + phi_dot A1``,
``B(phi) = B0 + cos(phi) Bc + sin(phi) Bs``,

so a model only has to supply ``A_parts`` and ``B_affine`` (and its nonlinear ``f``);
:class:`AffineLPVRobot` builds ``A``, ``B`` and the two standard output maps from them.
"""

from __future__ import annotations

from typing import ClassVar, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation.arrays import as_vector, check_finite
from coopdiag.errors import DimensionError

__all__ = ["AffineLPVRobot", "RobotModel", "model_key"]

FloatArray = NDArray[np.float64]


class RobotModel(Protocol):
    """The interface shared by the robot models (:class:`~coopdiag.models.omni3.Omni3`,
    :class:`~coopdiag.models.unicycle.Unicycle`)."""

    n_states: ClassVar[int]
    n_inputs: ClassVar[int]
    n_disturbances: ClassVar[int]
    phi_index: ClassVar[int]
    phidot_index: ClassVar[int]
    position_indices: ClassVar[tuple[int, int]]
    state_names: ClassVar[tuple[str, ...]]

    def A_parts(self) -> tuple[FloatArray, FloatArray]: ...

    def B_affine(self) -> tuple[FloatArray, FloatArray, FloatArray]: ...

    def A(self, phidot: float = 0.0) -> FloatArray: ...

    def B(self, phi: float = 0.0) -> FloatArray: ...

    def f(self, x: ArrayLike, u: ArrayLike) -> FloatArray: ...

    @property
    def Dx(self) -> FloatArray: ...

    @property
    def C_paper(self) -> FloatArray: ...

    @property
    def C_full(self) -> FloatArray: ...


def model_key(model: RobotModel) -> tuple[str, str]:
    """What identifies a robot model for the design caches: its class and its ``repr``.

    The models are frozen dataclasses whose ``repr`` lists every field (coefficient set,
    physical parameters), so two models with the same key have the same matrices. The
    engine's per-process design cache and model groups
    (:mod:`coopdiag.simulation._design`), the log pipeline's design cache
    (:func:`coopdiag.logs.pipeline.design_for`) and the on-disk cache of the live agents
    (:mod:`coopdiag.live.design_cache`) all key on this.
    """
    return type(model).__name__, repr(model)


class AffineLPVRobot:
    """Base of the robot models: ``A``, ``B``, ``C_paper``, ``C_full`` from the LPV parts.

    Subclasses define :meth:`A_parts` and :meth:`B_affine` (and ``f``, ``Dx``).
    """

    n_states: ClassVar[int] = 6
    #: indices of the scheduling variables phi and phi_dot in the state
    phi_index: ClassVar[int] = 2
    phidot_index: ClassVar[int] = 5
    #: indices of the planar position in the state
    position_indices: ClassVar[tuple[int, int]] = (0, 1)

    n_inputs: ClassVar[int]

    def A_parts(self) -> tuple[FloatArray, FloatArray]:
        """Return ``(A0, A1)`` with ``A(phi_dot) = A0 + phi_dot * A1``."""
        raise NotImplementedError

    @staticmethod
    def _damped_A0(s1: float, s3: float) -> FloatArray:
        """``A0`` shared by the robots: positions and heading integrate the velocities,
        linear damping ``s1`` on both planar velocities and ``s3`` on ``phi_dot``."""
        A0 = np.zeros((6, 6))
        A0[0, 3] = A0[1, 4] = A0[2, 5] = 1.0
        A0[3, 3] = A0[4, 4] = s1
        A0[5, 5] = s3
        return A0

    def _states_inputs(self, x: ArrayLike, u: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Batched states ``(..., 6)`` and inputs ``(..., n_inputs)`` for :meth:`f`, checked.

        Raises
        ------
        DimensionError
            Wrong trailing dimension or non-finite values.
        """
        xa = np.asarray(x, dtype=np.float64)
        ua = np.asarray(u, dtype=np.float64)
        if xa.ndim == 0 or xa.shape[-1] != self.n_states:
            raise DimensionError(
                f"x: expected shape (..., {self.n_states}), received {xa.shape}"
            )
        if ua.ndim == 0 or ua.shape[-1] != self.n_inputs:
            raise DimensionError(
                f"u: expected shape (..., {self.n_inputs}), received {ua.shape}"
            )
        check_finite(xa, "x")
        check_finite(ua, "u")
        return xa, ua

    def B_affine(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``(B0, Bc, Bs)`` with ``B(phi) = B0 + cos(phi) Bc + sin(phi) Bs``."""
        raise NotImplementedError

    def A(self, phidot: float = 0.0) -> FloatArray:
        """State matrix ``A(phi_dot) = A0 + phi_dot A1`` of model (11).

        Parameters
        ----------
        phidot : float
            Angular rate (rad/s), the scheduling variable of A.

        Returns
        -------
        ndarray, shape (6, 6)

        Raises
        ------
        DimensionError
            If ``phidot`` is not a finite scalar.
        """
        w = float(as_vector(phidot, "phidot", size=1)[0])
        A0, A1 = self.A_parts()
        return A0 + w * A1

    def B(self, phi: float = 0.0) -> FloatArray:
        """Input matrix ``B(phi) = B0 + cos(phi) Bc + sin(phi) Bs`` of model (11).

        Parameters
        ----------
        phi : float
            Heading (rad).

        Returns
        -------
        ndarray, shape (6, n_inputs)

        Raises
        ------
        DimensionError
            If ``phi`` is not a finite scalar.
        """
        p = float(as_vector(phi, "phi", size=1)[0])
        B0, Bc, Bs = self.B_affine()
        return np.asarray(B0 + np.cos(p) * Bc + np.sin(p) * Bs, dtype=np.float64)

    @property
    def C_paper(self) -> FloatArray:
        """The paper's output matrix, ``y = [xQ_dot, yQ_dot, phi]``, shape (3, 6)."""
        C = np.zeros((3, 6))
        C[0, 3] = C[1, 4] = C[2, 2] = 1.0
        return C

    @property
    def C_full(self) -> FloatArray:
        """Full sensor set (positions, phi, velocities, gyro): ``C = I6``."""
        return np.eye(6)
