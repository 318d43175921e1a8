r"""Kinematic robots: the pose integrates commanded body velocities (``cmd_vel``).

Robots that log velocity commands (``geometry_msgs/msg/Twist``) rather than wheel torques
are modelled at the velocity level: their own velocity controllers are assumed to track the
command, and an actuator fault is a shortfall of the *achieved* body velocity.

State and input
---------------
``x = [x, y, yaw, r]``: the pose in the beacons' frame, and ``r`` a copy of the yaw rate
(rad/s), measured by the gyro or taken from the fused velocity. Input ``u`` = the commanded
body velocity: ``(v, omega)`` for :class:`KinematicUnicycle` (forward speed, yaw rate) and
``(vx, vy, omega)`` for :class:`KinematicOmni`. With ``R(yaw)`` the planar rotation,

.. math::

    \dot x = B(\mathrm{yaw})\,(u + f) + D_x\, d, \qquad
    \begin{bmatrix}\dot x\\ \dot y\end{bmatrix} = R(\mathrm{yaw})\,v_b, \quad
    \dot{\mathrm{yaw}} = \omega, \quad \dot r = d,

where ``v_b = (v, 0)`` (unicycle) or ``(vx, vy)`` (omni) is the achieved body velocity,
``f`` the actuator fault and ``d`` an unknown input (the yaw acceleration). So ``A = 0``
(``A0 = A1 = 0``: nothing is damped, the model is a pure integrator of the command) and
``B(yaw) = B0 + cos(yaw) Bc + sin(yaw) Bs`` exactly, which is the LPV form of
:class:`~coopdiag.models.robot.AffineLPVRobot` that
:func:`~coopdiag.observers.robot.design_robot_observer` designs for.

Why the yaw-rate state
----------------------
The scheduled FAFE gain ``F(yaw) = F0 + cos(yaw) F1 + sin(yaw) F2`` is differentiated in
law (21) (``d/dt F(yaw) = yaw_rate (-sin F1 + cos F2)``), so the observer needs the yaw rate
as a measured output. The yaw rate is not a state of the pose kinematics (it is
``omega + f_omega``, an input), so it is carried as the extra state ``r`` whose derivative is
the unknown input ``d``. The relation ``r = omega + f_omega`` is not used: the model is
less informative than it could be, and exact. The UIO's ``E`` removes the ``r`` row
(``E D_x = 0``), so ``r`` never enters the fault estimate except through the scheduling.

Faults
------
*Velocity deficit* (additive): the robot achieves ``u + f``; a robot that drives ``0.1 m/s``
slower than commanded has ``f_v = -0.1``.

*Loss of effectiveness* (multiplicative): the robot achieves ``k_j u_j`` with
``0 <= k_j <= 1``. This is the additive fault ``f_j = -(1 - k_j) u_j``, which the FAFE
estimates like any other (it varies with the command, so the estimate lags it by the
estimator's time constant). The effectiveness is recovered from the estimate and the
command by least squares over a window,
``k_j = 1 + sum(f_hat_j u_j) / sum(u_j^2)`` (:func:`effectiveness`), meaningful only
where the command is not small (``sum(u_j^2)`` above a floor).

Existence of the UIO and the FAFE (``C = I4``: pose from cooperative localization / fusion,
``r`` from the gyro)
-----------------------------------------------------------------------------------------
* ``D_x`` full column rank and ``rank(C D_x) = rank(D_x)`` (Assumption 1): ``D_x = e_r``,
  both ranks 1. **Holds.**
* Invariant zeros of ``(A, D_x, C)``: with ``C = I`` the Rosenbrock matrix
  ``[[A - sI, D_x], [I, 0]]`` has full column rank for every ``s``: no zeros. **Holds**
  (and ``(C, E A)`` is detectable: ``C = I``).
* ``phi`` and ``phi_dot`` measured directly: ``yaw`` and ``r`` are unit rows of ``C``.
  **Holds.**
* ``M`` constant: ``A1 = 0``. **Holds** trivially.
* ``rank(C E F_x) = r`` with ``F_x = B(yaw)``: ``E = diag(1, 1, 1, 0)`` and ``B`` has a zero
  ``r`` row, so ``C E B(yaw) = B(yaw)``, of full column rank (2, resp. 3) at every heading
  (its pose rows are ``R(yaw)`` acting on the body velocity, plus the yaw row). **Holds.**

Why no disturbance on the pose rows: the FAFE condition needs ``rank(E B(yaw)) = m`` with
``rank(E) = 3 - rank(D_x)`` on the pose rows, so at most ``3 - m`` pose disturbances fit: none
for the omni (``m = 3``), one for the unicycle, and for the unicycle that one constant
direction would have to stay outside ``range B(yaw) = span{(cos yaw, sin yaw, 0), e_yaw}``
at every heading, which no constant planar direction does (it is the heading direction at
some yaw). Unmodelled pose disturbances (wheel slip, localization error) are left to the
residual thresholds. The design's identities are checked by
:meth:`~coopdiag.observers.uio.UIODesign.verify` in ``tests/models/test_kinematic.py``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation.arrays import check_finite
from coopdiag.errors import DimensionError
from coopdiag.models.robot import AffineLPVRobot

__all__ = ["KinematicOmni", "KinematicRobot", "KinematicUnicycle", "effectiveness"]

FloatArray = NDArray[np.float64]

STATE_NAMES: tuple[str, ...] = ("x", "y", "yaw", "yaw_rate")


@dataclass(frozen=True)
class KinematicRobot(AffineLPVRobot):
    """Base of the kinematic models: state ``[x, y, yaw, yaw_rate]``, ``A = 0``.

    Subclasses set ``n_inputs``, ``input_names`` and :meth:`body_velocity`.

    Attributes
    ----------
    n_states, n_disturbances : int
        4 and 1.
    Dx : ndarray, shape (4, 1)
        The unknown yaw acceleration on the yaw-rate state (module docstring).
    C_full : ndarray, shape (4, 4)
        Pose from localization, yaw rate from the gyro (``C = I4``).
    """

    n_states: ClassVar[int] = 4
    n_disturbances: ClassVar[int] = 1
    phi_index: ClassVar[int] = 2
    phidot_index: ClassVar[int] = 3
    position_indices: ClassVar[tuple[int, int]] = (0, 1)
    state_names: ClassVar[tuple[str, ...]] = STATE_NAMES
    input_names: ClassVar[tuple[str, ...]]
    #: the command's body-frame (vx, vy, wz) components each input takes (twist -> u)
    twist_columns: ClassVar[tuple[int, ...]]

    def body_velocity(self, u: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Body-frame ``(vx, vy, omega)`` of inputs ``u`` (..., n_inputs)."""
        raise NotImplementedError

    def A_parts(self) -> tuple[FloatArray, FloatArray]:
        """Return ``(A0, A1) = (0, 0)``: the pose integrates the command.

        Returns
        -------
        A0, A1 : ndarray, shape (4, 4)
        """
        return np.zeros((4, 4)), np.zeros((4, 4))

    def B_affine(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``(B0, Bc, Bs)`` with ``B(yaw) = B0 + cos(yaw) Bc + sin(yaw) Bs``.

        Column j is the response of ``x_dot`` to input j: the body velocity it commands
        rotated by ``R(yaw)``; the ``yaw_rate`` row is zero.

        Returns
        -------
        B0, Bc, Bs : ndarray, shape (4, n_inputs)
        """
        m = self.n_inputs
        B0, Bc, Bs = np.zeros((4, m)), np.zeros((4, m)), np.zeros((4, m))
        for j in range(m):
            e = np.zeros(m)
            e[j] = 1.0
            vx, vy, w = (float(a) for a in self.body_velocity(e))
            # [x_dot, y_dot] = [[c, -s], [s, c]] [vx, vy]
            Bc[0, j], Bs[0, j] = vx, -vy
            Bc[1, j], Bs[1, j] = vy, vx
            B0[2, j] = w
        return B0, Bc, Bs

    def f(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """Right-hand side ``x_dot = f(x, u)`` (no disturbance), batched.

        Parameters
        ----------
        x : array_like, shape (..., 4)
        u : array_like, shape (..., n_inputs)
            Commanded (achieved) body velocities.

        Returns
        -------
        ndarray, shape (..., 4)
            ``[R(yaw) (vx, vy), omega, 0]``.

        Raises
        ------
        DimensionError
            Wrong trailing dimension or non-finite values.
        """
        xa, ua = self._states_inputs(x, u)
        vx, vy, w = self.body_velocity(ua)
        yaw = xa[..., 2]
        c, s = np.cos(yaw), np.sin(yaw)
        out = np.zeros(np.broadcast_shapes(xa.shape, (*ua.shape[:-1], 4)))
        out[..., 0] = c * vx - s * vy
        out[..., 1] = s * vx + c * vy
        out[..., 2] = w
        return out

    def inputs_from_twist(self, twist: ArrayLike) -> FloatArray:
        """The model's inputs from body-frame twists ``(vx, vy, wz)``.

        Parameters
        ----------
        twist : array_like, shape (..., 3)

        Returns
        -------
        ndarray, shape (..., n_inputs)

        Raises
        ------
        DimensionError
            Wrong trailing dimension or non-finite values.
        """
        t = np.asarray(twist, dtype=np.float64)
        if t.ndim == 0 or t.shape[-1] != 3:
            raise DimensionError(f"twist: expected shape (..., 3), received {t.shape}")
        check_finite(t, "twist")
        return np.asarray(t[..., list(self.twist_columns)], dtype=np.float64)

    @property
    def Dx(self) -> FloatArray:
        """Disturbance matrix (4, 1): the unknown yaw acceleration on ``yaw_rate``."""
        D = np.zeros((4, 1))
        D[3, 0] = 1.0
        return D

    @property
    def C_paper(self) -> FloatArray:
        """The pose outputs ``[x, y, yaw]`` without a gyro, shape (3, 4) (the FAFE's
        scheduling then lacks the yaw rate: no design)."""
        return np.eye(4)[:3].copy()

    @property
    def C_full(self) -> FloatArray:
        """Pose and yaw rate: ``C = I4``."""
        return np.eye(4)


@dataclass(frozen=True)
class KinematicUnicycle(KinematicRobot):
    """Differential drive at the velocity level: inputs ``(v, omega)`` (m/s, rad/s)."""

    n_inputs: ClassVar[int] = 2
    input_names: ClassVar[tuple[str, ...]] = ("v", "omega")
    twist_columns: ClassVar[tuple[int, ...]] = (0, 2)

    def body_velocity(self, u: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(v, 0, omega)``: no lateral velocity."""
        return u[..., 0], np.zeros_like(u[..., 0]), u[..., 1]


@dataclass(frozen=True)
class KinematicOmni(KinematicRobot):
    """Holonomic robot at the velocity level: inputs ``(vx, vy, omega)`` (body frame)."""

    n_inputs: ClassVar[int] = 3
    input_names: ClassVar[tuple[str, ...]] = ("vx", "vy", "omega")
    twist_columns: ClassVar[tuple[int, ...]] = (0, 1, 2)

    def body_velocity(self, u: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(vx, vy, omega)`` as commanded."""
        return u[..., 0], u[..., 1], u[..., 2]


def effectiveness(
    fault_estimate: ArrayLike, command: ArrayLike, *, min_energy: float = 1e-6
) -> FloatArray:
    """Loss-of-effectiveness factors ``k_j`` from an additive fault estimate.

    With the achieved input ``k_j u_j`` the additive fault is ``f_j = -(1 - k_j) u_j``, so
    the least-squares fit of ``f_hat_j = (k_j - 1) u_j`` over the samples is
    ``k_j = 1 + sum(f_hat_j u_j) / sum(u_j^2)``.

    Parameters
    ----------
    fault_estimate : array_like, shape (T, m)
        The FAFE estimate over a window.
    command : array_like, shape (T, m)
        The commanded inputs over the same window.
    min_energy : float
        ``sum(u_j^2)`` below this gives NaN for channel j (the command carries no
        information about the effectiveness).

    Returns
    -------
    ndarray, shape (m,)
        ``k_j`` (NaN where the command is too small).

    Raises
    ------
    DimensionError
        Shapes differ, are not 2-D, or values are not finite.
    """
    f = np.asarray(fault_estimate, dtype=np.float64)
    u = np.asarray(command, dtype=np.float64)
    if f.ndim != 2 or f.shape != u.shape:
        raise DimensionError(
            f"fault_estimate and command: expected equal (T, m) shapes, received {f.shape} "
            f"and {u.shape}"
        )
    check_finite(f, "fault_estimate")
    check_finite(u, "command")
    energy = np.sum(u * u, axis=0)
    k = np.full(u.shape[1], np.nan)
    ok = energy > min_energy
    k[ok] = 1.0 + np.sum(f * u, axis=0)[ok] / energy[ok]
    return k
