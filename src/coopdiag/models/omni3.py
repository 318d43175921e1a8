"""Three-wheel omnidirectional robot: model (11) with the blocks of §5.2.

State ``x = [xQ, yQ, phi, xQ_dot, yQ_dot, phi_dot]``, input ``u = [tau1, tau2, tau3]``
(wheel torques). The model is linear-parameter-varying and exact:

``x_dot = A(phi_dot) x + B(phi) u``  with  ``A(phi_dot) = A0 + phi_dot * A1`` and
``B(phi) = B0 + cos(phi) Bc + sin(phi) Bs`` (docs/paper-notes.md M2),

so the nonlinear right-hand side :meth:`Omni3.f` equals ``A(x) x + B(x) u`` to rounding.
Drive directions are at 120°, 240° and 0° from the body axis.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag.errors import ArgumentError
from coopdiag.models.robot import AffineLPVRobot

__all__ = ["Omni3", "Omni3Params"]

FloatArray = NDArray[np.float64]
CoefficientSet = Literal["physical", "paper"]

#: Names of the states, in order.
STATE_NAMES: tuple[str, ...] = ("xQ", "yQ", "phi", "xQ_dot", "yQ_dot", "phi_dot")
INPUT_NAMES: tuple[str, ...] = ("tau1", "tau2", "tau3")

_SQ3 = float(np.sqrt(3.0))


@dataclass(frozen=True)
class Omni3Params:
    """Physical parameters of Table 1.

    Parameters
    ----------
    mass : float
        Robot mass m (kg).
    wheel_radius : float
        Common wheel radius r (m).
    wheel_distance : float
        Distance D of the wheels from the rotation point Q (m).
    torque_gain : float
        Driving torque gain K.
    friction : float
        Linear friction coefficient (the paper's beta).
    wheel_inertia : float
        Common moment of inertia of the wheels I0 (kg m^2).
    body_inertia : float
        Moment of inertia of the robot about Q, I_Q (kg m^2).
    """

    mass: float = 10.0
    wheel_radius: float = 0.04
    wheel_distance: float = 0.2
    torque_gain: float = 25.9
    friction: float = 0.02
    wheel_inertia: float = 0.008
    body_inertia: float = 0.2

    def __post_init__(self) -> None:
        for name in (
            "mass",
            "wheel_radius",
            "wheel_distance",
            "torque_gain",
            "wheel_inertia",
            "body_inertia",
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ArgumentError(f"{name}: expected a finite positive number, received {v!r}")
        if not (np.isfinite(self.friction) and self.friction >= 0):
            raise ArgumentError(
                f"friction: expected a finite non-negative number, received {self.friction!r}"
            )


def _coefficients(p: Omni3Params, which: CoefficientSet) -> dict[str, float]:
    m, r, D = p.mass, p.wheel_radius, p.wheel_distance
    K, beta, I0, IQ = p.torque_gain, p.friction, p.wheel_inertia, p.body_inertia
    lin = 3.0 * I0 + 2.0 * m * r**2
    rot = 3.0 * I0 * D**2 + IQ * r**2
    s2 = 3.0 * I0 / lin
    s3 = -3.0 * beta * D**2 / rot
    v1 = K * r / lin
    if which == "physical":
        s1 = -3.0 * beta / lin
        v2 = K * r * D / rot
    elif which == "paper":
        # The printed formulas (units off, D missing): s1 = -0.0034, v2 = 809.375.
        s1 = -3.0 * beta * lin
        v2 = K * r / rot
    else:
        raise ArgumentError(
            f"coefficients: expected 'physical' or 'paper', received {which!r}"
        )
    return {"s1": s1, "s2": s2, "s3": s3, "v1": v1, "v2": v2}


@dataclass(frozen=True, init=False)
class Omni3(AffineLPVRobot):
    """The three-wheel omnidirectional robot of §5.1–5.2 (docs/paper-notes.md M1, M2).

    Parameters
    ----------
    coefficients : {"physical", "paper"}
        ``"physical"`` (default): s1 = -3 beta/(3 I0 + 2 m r^2), v2 = K r D/(3 I0 D^2 + I_Q r^2),
        which a Newton-Euler derivation reproduces. ``"paper"``: the printed numbers
        s1 = -0.0034, v2 = 809.375 (docs/paper-notes.md M1).
    params : Omni3Params
        Physical parameters (Table 1 by default).

    Attributes
    ----------
    n_states, n_inputs, n_disturbances : int
        6, 3 and 2.
    Dx : ndarray, shape (6, 2)
        The two non-zero columns of the printed disturbance matrix (docs/paper-notes.md M3).
    Dx_printed : ndarray, shape (6, 3)
        The printed disturbance matrix, with its all-zero third column (rank 2).
    C_paper : ndarray, shape (3, 6)
        The paper's outputs ``[xQ_dot, yQ_dot, phi]``.
    C_full : ndarray, shape (6, 6)
        All six states (positions from cooperative localization, a gyro for phi_dot).
    """

    coefficients_set: CoefficientSet
    params: Omni3Params

    n_inputs: ClassVar[int] = 3
    n_disturbances: ClassVar[int] = 2
    state_names: ClassVar[tuple[str, ...]] = STATE_NAMES
    input_names: ClassVar[tuple[str, ...]] = INPUT_NAMES

    def __init__(
        self, coefficients: CoefficientSet = "physical", params: Omni3Params | None = None
    ) -> None:
        _coefficients(params or Omni3Params(), coefficients)  # validates the name
        object.__setattr__(self, "coefficients_set", coefficients)
        object.__setattr__(self, "params", params if params is not None else Omni3Params())

    # ------------------------------------------------------------------ coefficients
    def coefficients(self) -> dict[str, float]:
        """Return the model coefficients ``s1, s2, s3, v1, v2``.

        Returns
        -------
        dict
            Coefficient name -> value for the chosen set.
        """
        return _coefficients(self.params, self.coefficients_set)

    # ------------------------------------------------------------------ matrices
    def A_parts(self) -> tuple[FloatArray, FloatArray]:
        """Return ``(A0, A1)`` with ``A(phi_dot) = A0 + phi_dot * A1``.

        Returns
        -------
        A0, A1 : ndarray, shape (6, 6)
        """
        c = self.coefficients()
        A0 = self._damped_A0(c["s1"], c["s3"])
        A1 = np.zeros((6, 6))
        A1[3, 4] = -c["s2"]
        A1[4, 3] = c["s2"]
        return A0, A1

    def B_affine(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``(B0, Bc, Bs)`` with ``B(phi) = B0 + cos(phi) Bc + sin(phi) Bs`` exactly.

        Returns
        -------
        B0, Bc, Bs : ndarray, shape (6, 3)
        """
        c = self.coefficients()
        v1, v2 = c["v1"], c["v2"]
        B0 = np.zeros((6, 3))
        B0[5, :] = v2
        Bc = np.zeros((6, 3))
        Bs = np.zeros((6, 3))
        # beta1 = -sqrt3 sin - cos, beta2 = sqrt3 sin - cos (row xQ_dot)
        Bc[3] = [-v1, -v1, 2.0 * v1]
        Bs[3] = [-_SQ3 * v1, _SQ3 * v1, 0.0]
        # beta3 = sqrt3 cos - sin, beta4 = -sqrt3 cos - sin (row yQ_dot)
        Bc[4] = [_SQ3 * v1, -_SQ3 * v1, 0.0]
        Bs[4] = [-v1, -v1, 2.0 * v1]
        return B0, Bc, Bs

    def betas(self, phi: float) -> FloatArray:
        """The variable elements ``beta1..beta4`` of §5.1 at heading ``phi``.

        Parameters
        ----------
        phi : float
            Heading (rad).

        Returns
        -------
        ndarray, shape (4,)
        """
        s, c = np.sin(phi), np.cos(phi)
        return np.array([-_SQ3 * s - c, _SQ3 * s - c, _SQ3 * c - s, -_SQ3 * c - s])

    # ------------------------------------------------------------------ dynamics
    def f(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """Nonlinear right-hand side ``x_dot = f(x, u)`` of model (11).

        Batched: ``x`` of shape ``(..., 6)`` and ``u`` of shape ``(..., 3)`` broadcast.

        Parameters
        ----------
        x : array_like, shape (..., 6)
            States.
        u : array_like, shape (..., 3)
            Wheel torques (faults and disturbances are the caller's to add).

        Returns
        -------
        ndarray, shape (..., 6)

        Raises
        ------
        DimensionError
            Wrong trailing dimension or non-finite values.
        """
        xa, ua = self._states_inputs(x, u)
        c = self.coefficients()
        s1, s2, s3, v1, v2 = c["s1"], c["s2"], c["s3"], c["v1"], c["v2"]
        phi, vx, vy, w = xa[..., 2], xa[..., 3], xa[..., 4], xa[..., 5]
        t1, t2, t3 = ua[..., 0], ua[..., 1], ua[..., 2]
        sn, cs = np.sin(phi), np.cos(phi)
        b1 = -_SQ3 * sn - cs
        b2 = _SQ3 * sn - cs
        b3 = _SQ3 * cs - sn
        b4 = -_SQ3 * cs - sn
        out = np.empty(np.broadcast_shapes(xa.shape, (*ua.shape[:-1], 6)))
        out[..., 0] = vx
        out[..., 1] = vy
        out[..., 2] = w
        out[..., 3] = s1 * vx - s2 * w * vy + v1 * (b1 * t1 + b2 * t2 + 2.0 * cs * t3)
        out[..., 4] = s2 * w * vx + s1 * vy + v1 * (b3 * t1 + b4 * t2 + 2.0 * sn * t3)
        out[..., 5] = s3 * w + v2 * (t1 + t2 + t3)
        return out

    # ------------------------------------------------------------------ disturbance, outputs
    @property
    def Dx_printed(self) -> FloatArray:
        """The disturbance matrix as printed in §6 (transposed there), shape (6, 3), rank 2."""
        return np.array(
            [
                [0.05, 0.2, 2.0, 0.0, 0.6, 0.0],
                [0.0, 0.3, 0.0, 1.0, 0.0, 0.02],
                [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ]
        ).T

    @property
    def Dx(self) -> FloatArray:
        """Disturbance matrix, the two non-zero columns of :attr:`Dx_printed`, shape (6, 2)."""
        return self.Dx_printed[:, :2].copy()

    def polytope_bounds(self) -> tuple[FloatArray, FloatArray]:
        """The paper's bounds (24) ``B_min``, ``B_max`` on the x1 block, shape (4, 3) each.

        Kept only to show that the printed set-up is infeasible (docs/paper-notes.md F3):
        b1, b2 are read as v1, v2; the bound ±(sqrt3 + 1) v1 overestimates beta's range
        [-2, 2] and columns 1 and 2 coincide (rank 2).

        Returns
        -------
        B_min, B_max : ndarray, shape (4, 3)
        """
        c = self.coefficients()
        b1, b2 = c["v1"], c["v2"]
        k = (_SQ3 + 1.0) * b1
        B_max = np.array([[0.0, 0.0, 0.0], [k, k, 2 * b1], [k, k, 2 * b1], [b2, b2, b2]])
        B_min = B_max.copy()
        B_min[1:3] *= -1.0
        return B_min, B_max
