r"""A differential-drive (unicycle) robot with the same LPV interface as :class:`Omni3`.

State ``x = [xQ, yQ, phi, xQ_dot, yQ_dot, phi_dot]`` (world-frame position, heading and
their rates, Q the midpoint of the wheel axle), input ``u = [tau_right, tau_left]``.

Derivation
----------
Two wheels of radius r sit at ``Q +/- D e_l`` on the axle, where ``e_f = (cos phi, sin phi)``
is the heading and ``e_l = (-sin phi, cos phi)`` the lateral direction. Write the world
velocity ``v = (xQ_dot, yQ_dot)``, its forward and lateral parts ``v_f = e_f.v``,
``v_l = e_l.v``.

* Rolling without longitudinal slip: ``r omega_R = v_f + D phi_dot``,
  ``r omega_L = v_f - D phi_dot``.
* Wheel i (right/left) is driven by ``K tau_i`` against the bearing friction
  ``beta omega_i`` and pushes the body forward with ``F_i``:
  ``I0 omega_i' = K tau_i - beta omega_i - r F_i``.
* The wheels may slip sideways; the ground resists lateral slip with a linear damping force
  ``-c_l v_l e_l``.
* Body (mass m, inertia I_Q about Q): ``m v' = (F_R + F_L) e_f - c_l v_l e_l``,
  ``I_Q phi_dot' = D (F_R - F_L)``.

Eliminating the wheel forces (``e_f' = phi_dot e_l``) gives, exactly,

.. math::

    (m + 2 I_0/r^2)\, e_f\cdot v' &= \tfrac{K}{r}(\tau_R+\tau_L) - \tfrac{2\beta}{r^2} v_f
        - \tfrac{2 I_0}{r^2}\dot\phi\, v_l, \\
    m\, e_l\cdot v' &= -c_l\, v_l, \\
    (I_Q + 2 I_0 D^2/r^2)\,\ddot\phi &= \tfrac{K D}{r}(\tau_R-\tau_L)
        - \tfrac{2\beta D^2}{r^2}\dot\phi .

In world-frame velocities ``v' = e_f (e_f.v') + e_l (e_l.v')``: the damping terms carry
``e_f e_f^T`` and ``e_l e_l^T`` (entries in cos 2phi, sin 2phi) and the wheel-inertia term
carries ``phi_dot e_f e_l^T``, whose symmetric part also depends on 2phi. **So the general
differential drive is not of the form A(phi_dot) = A0 + phi_dot A1**: its A depends on phi
as well. It is exactly of that form under two modelling assumptions, which this class
makes:

1. the wheels' spin inertia is neglected in the translational balance, ``I0 = 0`` (their
   mass is part of m), which removes the ``phi_dot v_l`` term; for consistency it is
   neglected in the rotational balance as well;
2. isotropic ground friction: the lateral slip damping equals the longitudinal one,
   ``c_l = 2 beta / r^2``, so that ``e_f e_f^T + e_l e_l^T = I`` leaves ``-k v``.

Then, with ``s1 = -2 beta/(m r^2)``, ``s3 = -2 beta D^2/(I_Q r^2)``, ``v1 = K/(m r)``,
``v2 = K D/(I_Q r)``:

``xQ_dot' = s1 xQ_dot + v1 cos(phi) (tau_R + tau_L)``,
``yQ_dot' = s1 yQ_dot + v1 sin(phi) (tau_R + tau_L)``,
``phi_dot' = s3 phi_dot + v2 (tau_R - tau_L)``,

i.e. ``A(phi_dot) = A0 + phi_dot A1`` with ``A1 = 0`` (s2 = 0: there is no wheel-inertia
coupling) and ``B(phi) = B0 + cos(phi) Bc + sin(phi) Bs`` exactly; :meth:`Unicycle.f`
equals ``A x + B(phi) u`` to rounding. The test module checks this against an independent
Newton-Euler implementation of the general equations above (with ``I0 = 0`` and the
isotropic ``c_l``), and that ``I0 > 0`` leaves the form. A lateral slip damping is what
makes the robot model live in the same state space as :class:`Omni3`: with an ideal
non-holonomic constraint ``v_l = 0`` the velocity state would be 1-D (``v_f``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag.errors import ArgumentError
from coopdiag.models.robot import AffineLPVRobot

__all__ = ["Unicycle", "UnicycleParams"]

FloatArray = NDArray[np.float64]

STATE_NAMES: tuple[str, ...] = ("xQ", "yQ", "phi", "xQ_dot", "yQ_dot", "phi_dot")
INPUT_NAMES: tuple[str, ...] = ("tau_right", "tau_left")


@dataclass(frozen=True)
class UnicycleParams:
    """Physical parameters of the differential-drive robot (defaults: Table 1's values).

    Parameters
    ----------
    mass : float
        Robot mass m (kg), wheels included.
    wheel_radius : float
        Wheel radius r (m).
    wheel_distance : float
        Distance D of each wheel from Q along the axle (half the track width, m).
    torque_gain : float
        Driving torque gain K.
    friction : float
        Bearing friction coefficient beta of each wheel (N m s); the lateral slip damping
        is ``2 beta / r^2`` (isotropic ground friction, see the module docstring).
    body_inertia : float
        Moment of inertia about Q, I_Q (kg m^2).

    Raises
    ------
    ArgumentError
        A non-positive or non-finite parameter (friction may be 0).
    """

    mass: float = 10.0
    wheel_radius: float = 0.04
    wheel_distance: float = 0.2
    torque_gain: float = 25.9
    friction: float = 0.02
    body_inertia: float = 0.2

    def __post_init__(self) -> None:
        for name in ("mass", "wheel_radius", "wheel_distance", "torque_gain", "body_inertia"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ArgumentError(f"{name}: expected a finite positive number, received {v!r}")
        f = self.friction
        if not (isinstance(f, (int, float)) and np.isfinite(f) and f >= 0):
            raise ArgumentError(
                f"friction: expected a finite non-negative number, received {f!r}"
            )


@dataclass(frozen=True, init=False)
class Unicycle(AffineLPVRobot):
    """Differential-drive robot, exactly LPV in the form of :class:`Omni3`.

    Parameters
    ----------
    params : UnicycleParams, optional
        Physical parameters (defaults of :class:`UnicycleParams`).

    Attributes
    ----------
    n_states, n_inputs, n_disturbances : int
        6, 2 and 2.
    Dx : ndarray, shape (6, 2)
        Disturbance matrix: an unknown world-frame acceleration (m/s^2) on xQ_dot, yQ_dot.
    C_paper : ndarray, shape (3, 6)
        The paper-like outputs ``[xQ_dot, yQ_dot, phi]``.
    C_full : ndarray, shape (6, 6)
        All six states.

    Notes
    -----
    The model and its two assumptions (no wheel spin inertia, isotropic ground friction)
    are derived in the module docstring.
    """

    params: UnicycleParams

    n_inputs: ClassVar[int] = 2
    n_disturbances: ClassVar[int] = 2
    state_names: ClassVar[tuple[str, ...]] = STATE_NAMES
    input_names: ClassVar[tuple[str, ...]] = INPUT_NAMES

    def __init__(self, params: UnicycleParams | None = None) -> None:
        if params is not None and not isinstance(params, UnicycleParams):
            raise ArgumentError(
                f"params: expected a UnicycleParams, received {type(params).__name__}"
            )
        object.__setattr__(self, "params", params if params is not None else UnicycleParams())

    def coefficients(self) -> dict[str, float]:
        """Return the model coefficients ``s1, s2, s3, v1, v2`` (named as for Omni3).

        ``s1 = -2 beta/(m r^2)``, ``s2 = 0``, ``s3 = -2 beta D^2/(I_Q r^2)``,
        ``v1 = K/(m r)``, ``v2 = K D/(I_Q r)``.

        Returns
        -------
        dict
            Coefficient name -> value.
        """
        p = self.params
        m, r, D = p.mass, p.wheel_radius, p.wheel_distance
        K, beta, IQ = p.torque_gain, p.friction, p.body_inertia
        return {
            "s1": -2.0 * beta / (m * r**2),
            "s2": 0.0,
            "s3": -2.0 * beta * D**2 / (IQ * r**2),
            "v1": K / (m * r),
            "v2": K * D / (IQ * r),
        }

    def A_parts(self) -> tuple[FloatArray, FloatArray]:
        """Return ``(A0, A1)`` with ``A(phi_dot) = A0 + phi_dot * A1`` (here ``A1 = 0``).

        Returns
        -------
        A0, A1 : ndarray, shape (6, 6)
        """
        c = self.coefficients()
        A0 = self._damped_A0(c["s1"], c["s3"])
        return A0, np.zeros((6, 6))

    def B_affine(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``(B0, Bc, Bs)`` with ``B(phi) = B0 + cos(phi) Bc + sin(phi) Bs`` exactly.

        Returns
        -------
        B0, Bc, Bs : ndarray, shape (6, 2)
        """
        c = self.coefficients()
        B0 = np.zeros((6, 2))
        B0[5] = [c["v2"], -c["v2"]]
        Bc = np.zeros((6, 2))
        Bc[3] = [c["v1"], c["v1"]]
        Bs = np.zeros((6, 2))
        Bs[4] = [c["v1"], c["v1"]]
        return B0, Bc, Bs

    def f(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """Nonlinear right-hand side ``x_dot = f(x, u)``, batched.

        Parameters
        ----------
        x : array_like, shape (..., 6)
            States.
        u : array_like, shape (..., 2)
            Wheel torques ``[tau_right, tau_left]``.

        Returns
        -------
        ndarray, shape (..., 6)
            Broadcast over the leading dimensions of ``x`` and ``u``.

        Raises
        ------
        DimensionError
            Wrong trailing dimension or non-finite values.
        """
        xa, ua = self._states_inputs(x, u)
        c = self.coefficients()
        phi, vx, vy, w = xa[..., 2], xa[..., 3], xa[..., 4], xa[..., 5]
        ts = ua[..., 0] + ua[..., 1]
        td = ua[..., 0] - ua[..., 1]
        out = np.empty(np.broadcast_shapes(xa.shape, (*ua.shape[:-1], 6)))
        out[..., 0] = vx
        out[..., 1] = vy
        out[..., 2] = w
        out[..., 3] = c["s1"] * vx + c["v1"] * np.cos(phi) * ts
        out[..., 4] = c["s1"] * vy + c["v1"] * np.sin(phi) * ts
        out[..., 5] = c["s3"] * w + c["v2"] * td
        return out

    @property
    def Dx(self) -> FloatArray:
        """Disturbance matrix (6, 2): ground drift (slip) velocities on xQ and yQ.

        A disturbance on the velocity rows would span the whole plane in which the wheel
        forces act, so the UIO's projection ``E`` would also remove the fault directions
        (rank(C E F_x) = 1 < 2, no fault estimator). Slip entering the kinematics keeps
        the actuator faults separable.
        """
        D = np.zeros((6, 2))
        D[0, 0] = D[1, 1] = 1.0
        return D
