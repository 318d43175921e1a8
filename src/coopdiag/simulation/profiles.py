"""Fault and disturbance profiles, evaluated on a time grid (vectorized over time).

Faults are additive actuator faults ``f(t)`` entering the plant through ``F_x = B(x)``
(the paper's (15)): the torque applied to actuator ``a`` is ``u_a + f_a(t)``.

- ``abrupt``: ``f = magnitude`` on ``[start, end)``;
- ``ramp`` (incipient): ``f = magnitude * min(1, (t - start) / ramp_time)`` on ``[start, end)``;
- ``intermittent``: ``f = magnitude`` when ``(t - start) mod period < duty * period``,
  on ``[start, end)``;
- a kind registered since: ``magnitude`` times its ``shape`` on ``[start, end)``.

The shapes are those of the fault-kind registry (:mod:`coopdiag.diagnosis.fault_kinds`);
an unknown kind raises.

Several faults on the same actuator add up.

The disturbance ``d(t)`` (q channels, entering through ``Dx``) is
``amplitude * (sum_k A_k sin(w_k t + phase_k) + n(t))`` where ``n`` is band-limited noise:
white Gaussian noise through the exact discretization of a first-order low-pass of
cut-off ``f_c`` Hz, ``n_{j+1} = a n_j + sqrt(1 - a^2) * noise_std * w_j``,
``a = exp(-2 pi f_c h)``, stationary from the first sample. It is drawn from the run's
generator, independently per robot and channel.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from coopdiag.diagnosis.fault_kinds import fault_kind
from coopdiag.errors import DimensionError
from coopdiag.simulation.scenario_faults import DisturbanceConfig, FaultConfig

__all__ = ["disturbance_signal", "fault_profile", "fault_signal"]

FloatArray = NDArray[np.float64]


def fault_profile(fault: FaultConfig, t: ArrayLike) -> FloatArray:
    """Value of one fault at the times ``t`` (see the module docstring).

    Parameters
    ----------
    fault : FaultConfig
    t : array_like, shape (T,)
        Times (s).

    Returns
    -------
    ndarray, shape (T,)

    Raises
    ------
    ArgumentError
        A kind the fault-kind registry does not know.
    """
    ta = np.asarray(t, dtype=np.float64).reshape(-1)
    end = math.inf if fault.end is None else fault.end
    active = (ta >= fault.start) & (ta < end)
    shape = np.asarray(fault_kind(fault.kind).shape(ta - fault.start, fault), dtype=np.float64)
    if shape.shape != ta.shape:
        raise DimensionError(
            f"fault kind {fault.kind!r}: its shape returned {shape.shape} values for "
            f"{ta.shape} times; it must be vectorized over the times"
        )
    return np.where(active, fault.magnitude * shape, 0.0)


def fault_signal(
    faults: Sequence[FaultConfig], n_robots: int, n_inputs: int, t: ArrayLike
) -> FloatArray:
    """All faults of a team at the times ``t``.

    Parameters
    ----------
    faults : sequence of FaultConfig
    n_robots, n_inputs : int
        Team size and number of actuators per robot.
    t : array_like, shape (T,)

    Returns
    -------
    ndarray, shape (T, n_robots, n_inputs)

    Raises
    ------
    DimensionError
        If a fault names a robot or actuator outside the team.
    """
    ta = np.asarray(t, dtype=np.float64).reshape(-1)
    out = np.zeros((ta.size, n_robots, n_inputs))
    for k, f in enumerate(faults):
        if not (0 <= f.robot < n_robots and 0 <= f.actuator < n_inputs):
            raise DimensionError(
                f"faults[{k}]: robot {f.robot}, actuator {f.actuator} outside "
                f"0..{n_robots - 1}, 0..{n_inputs - 1}"
            )
        out[:, f.robot, f.actuator] += fault_profile(f, ta)
    return out


def disturbance_signal(
    cfg: DisturbanceConfig,
    n_robots: int,
    n_disturbances: int,
    t: ArrayLike,
    rng: np.random.Generator,
) -> FloatArray:
    """The disturbance ``d(t)`` of every robot on a uniform time grid.

    Parameters
    ----------
    cfg : DisturbanceConfig
    n_robots, n_disturbances : int
    t : array_like, shape (T,)
        Uniform grid (s); the noise filter uses its spacing.
    rng : numpy.random.Generator
        Source of the band-limited noise (drawn only when ``noise_std > 0``).

    Returns
    -------
    ndarray, shape (T, n_robots, n_disturbances)

    Raises
    ------
    DimensionError
        If a sinusoid names a channel outside ``0..n_disturbances-1`` or the grid is not
        uniform while noise is requested.
    """
    ta = np.asarray(t, dtype=np.float64).reshape(-1)
    base = np.zeros((ta.size, n_disturbances))
    for k, s in enumerate(cfg.sinusoids):
        if not 0 <= s.channel < n_disturbances:
            raise DimensionError(
                f"disturbance.sinusoids[{k}].channel: {s.channel} outside 0..{n_disturbances - 1}"
            )
        base[:, s.channel] += s.amplitude * np.sin(s.frequency * ta + s.phase)
    out = np.broadcast_to(base[:, None, :], (ta.size, n_robots, n_disturbances)).copy()
    if cfg.noise_std > 0 and ta.size > 0:
        h = float(ta[1] - ta[0]) if ta.size > 1 else 1.0
        if ta.size > 2 and not np.allclose(np.diff(ta), h, rtol=1e-9, atol=1e-12):
            raise DimensionError("t: band-limited noise needs a uniform time grid")
        a = math.exp(-2.0 * math.pi * cfg.noise_bandwidth * h)
        w = rng.standard_normal((ta.size, n_robots, n_disturbances))
        # stationary start: the first sample already has the stationary variance
        drive = w * math.sqrt(1.0 - a * a)
        drive[0] = w[0]
        n = lfilter([1.0], [1.0, -a], drive, axis=0)
        out += cfg.noise_std * n
    return np.asarray(cfg.amplitude * out, dtype=np.float64)
