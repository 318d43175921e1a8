"""Typed structures of a team run, shared by the engine's stages and its compiled kernel.

Every structure is a ``NamedTuple`` of scalars and float64/int64 arrays, so that numba
compiles a function taking it like any tuple (attribute access, no boxing) and the numpy
path reads the same fields. Arrays stacked over robots have the robot as their first axis
(``(R, ...)``), over model groups the group (``(G, ...)``: a team of one robot model
shares one set of matrices, ``gid[i]`` is robot ``i``'s group), over time the step or
the sample (``(steps, R, ...)``).

Fixed during a run: :class:`Timing`, :class:`PlantMats`, :class:`ObserverMats`,
:class:`OutputMap`, :class:`ControlParams`. Generated per block of steps: :class:`Block`.
Updated in place: :class:`TeamState` (the robots' state) and :class:`Series` (the stored
series, every ``store_every`` steps).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from coopdiag.simulation import _pages

__all__ = ["Block", "ControlParams", "ObserverMats", "OutputMap", "PlantMats", "Series",
           "TeamState", "Timing"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class Timing(NamedTuple):
    """Steps and rates (in steps) of a run, and the residual filter gain."""

    n_steps: int  #: N: the run integrates steps 0 .. N - 1 and stores up to step N
    dt: float  #: integration step (s)
    sensor_every: int  #: steps between two sensor samples (ZOH in between)
    control_every: int  #: steps between two control updates (held in between)
    store_every: int  #: steps between two stored samples
    alpha: float  #: residual low-pass gain per step, ``r += alpha (||e_y|| - r)``


class PlantMats(NamedTuple):
    """The plant in LPV form per model group: ``x' = (A0 + w A1) x + B(phi)(u + f) + Dx d``.

    ``B(phi) = B0 + cos(phi) Bc + sin(phi) Bs``; ``w`` is state ``phidot_i``, ``phi`` state
    ``phi_i``. Arrays ``(G, n, n)``, ``(G, n, r)`` and ``(G, n, q)``.
    """

    A0: FloatArray
    A1: FloatArray
    B0: FloatArray
    Bc: FloatArray
    Bs: FloatArray
    Dx: FloatArray
    phi_i: int
    phidot_i: int


class ObserverMats(NamedTuple):
    """The UIO (16) + FAFE (21)-(22) per model group (``RobotObserverDesign`` fields).

    ``M, Ly`` ``(G, n, n)``/``(G, n, p)``; ``Py0, Py1`` ``(G, n, p)``: ``P_y(phidot)``;
    ``EB0, EBc, EBs`` ``(G, n, r)``: ``E B(phi)``; ``F0, F1, F2`` ``(G, r, p)``:
    ``F(phi)``; ``Psi`` ``(G, r, r)``; ``sigma`` ``(G,)``; ``C`` ``(p, n)`` (one output
    map for the team); ``phi_out``/``phidot_out``: the outputs measuring phi / phi_dot
    (-1: none).
    """

    M: FloatArray
    Ly: FloatArray
    C: FloatArray
    Py0: FloatArray
    Py1: FloatArray
    EB0: FloatArray
    EBc: FloatArray
    EBs: FloatArray
    F0: FloatArray
    F1: FloatArray
    F2: FloatArray
    Psi: FloatArray
    sigma: FloatArray
    phi_out: int
    phidot_out: int


class OutputMap(NamedTuple):
    """Which state each output measures, and the position and velocity outputs.

    ``out_state[j]``: the state output ``j`` measures; ``out_pos_axis[j]``: 0 / 1 for the
    localized x / y position outputs (fix + dead reckoning), -1 for a local sensor;
    ``vel_out``: the two outputs of the measured velocities (dead reckoning).
    """

    out_state: IntArray
    out_pos_axis: IntArray
    vel_out: IntArray


class ControlParams(NamedTuple):
    """Computed torque + PID (:mod:`coopdiag.simulation.controllers`) and its switches."""

    kp: float
    ki: float
    kd: float
    fault_tolerant: bool  #: subtract the fault estimate from the input
    u_max: float  #: torque limit (inf: none)
    feedback_y: bool  #: feed back the measurement (True) or the estimate x_hat
    wrap_heading: bool
    lookahead: float  #: > 0: heading along the path (lateral-error correction)


class Block(NamedTuple):
    """Inputs of the steps ``[kb, ke)``: references, faults, disturbances, sensor noise."""

    kb: int
    ke: int
    j0: int  #: first sensor sample of the block
    ref_x: FloatArray  #: (ke - kb, R, n)
    ref_a: FloatArray  #: (ke - kb, R, 3)
    fault_half: FloatArray  #: half steps 2 kb .. min(2 ke, 2 N), (., R, r)
    dist_half: FloatArray  #: (., R, q)
    noise: FloatArray  #: (samples, R, p), the first being sample j0


class TeamState(NamedTuple):
    """The robots' state, (R, ...) arrays updated in place by the kernel / numpy path."""

    x: FloatArray  #: plant state (R, n)
    z: FloatArray  #: UIO state (R, n)
    xi: FloatArray  #: FAFE state (R, r)
    y: FloatArray  #: held outputs (R, p)
    integ: FloatArray  #: PID integrals (R, 3)
    uh: FloatArray  #: held input (R, r)
    resid: FloatArray  #: filtered residual (R,)
    odo: FloatArray  #: dead-reckoned displacement since t = 0 (R, 2)
    fix: FloatArray  #: position of the last applied fix (R, 2)
    odo_fix: FloatArray  #: ``odo`` at that fix's instant (R, 2)

    @classmethod
    def initial(cls, x: FloatArray, p: int, r: int) -> TeamState:
        """The state at t = 0 for plant states ``x`` (R, n); the fix: the known pose."""
        R, n = x.shape
        return cls(x=x, z=np.zeros((R, n)), xi=np.zeros((R, r)), y=np.zeros((R, p)),
                   integ=np.zeros((R, 3)), uh=np.zeros((R, r)), resid=np.zeros(R),
                   odo=np.zeros((R, 2)), fix=x[:, :2].copy(), odo_fix=np.zeros((R, 2)))


class Series(NamedTuple):
    """The stored series, (T, R, ...) arrays, NaN where not (yet) stored."""

    x: FloatArray
    xh: FloatArray
    y: FloatArray
    u: FloatArray
    fh: FloatArray
    res: FloatArray
    ref: FloatArray
    f: FloatArray

    @classmethod
    def empty(cls, T: int, R: int, n: int, p: int, r: int, fill: bool = True) -> Series:
        """All-NaN series of ``T`` samples (``fill=False``: not yet filled).

        Large arrays are in base pages (:mod:`~coopdiag.simulation._pages`: their first
        touch is faster on a virtual machine).
        """
        def nan(*shape: int) -> FloatArray:
            a = _pages.empty(*shape)
            if fill:
                a.fill(np.nan)
            return a

        return cls(x=nan(T, R, n), xh=nan(T, R, n), y=nan(T, R, p), u=nan(T, R, r),
                   fh=nan(T, R, r), res=nan(T, R), ref=nan(T, R, n), f=nan(T, R, r))
