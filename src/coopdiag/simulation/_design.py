"""Engine stage: the robots' output map and observer designs (UIO + FAFE), cached per process.

The one-time observer design (LMIs) is cached per (model, C, observer parameters) within a
process (:func:`clear_design_cache`); :func:`learning_rate` gives the FAFE ``Psi``.
"""

from __future__ import annotations

import time as _time
from collections.abc import Hashable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from coopdiag.models.registry import output_matrix
from coopdiag.models.robot import RobotModel, model_key
from coopdiag.simulation.scenario import ObserverConfig, Scenario

if TYPE_CHECKING:  # the observers (cvxpy) are imported when a design is first made
    from coopdiag.observers.robot import RobotObserverDesign

__all__ = ["clear_design_cache", "learning_rate", "model_key", "observer_design",
           "output_matrix"]

FloatArray = NDArray[np.float64]

#: Observer designs cached within the process: key -> design.
_DESIGN_CACHE: dict[tuple[Hashable, ...], RobotObserverDesign] = {}


def clear_design_cache() -> None:
    """Forget the observer designs cached by :func:`observer_design`."""
    _DESIGN_CACHE.clear()


def observer_design(model: RobotModel, C: FloatArray, scenario: Scenario
                    ) -> tuple[RobotObserverDesign, float]:
    """The robot's UIO + FAFE design, from the process cache or designed now.

    Parameters
    ----------
    model : RobotModel
    C : ndarray, shape (p, n)
    scenario : Scenario
        Its ``[observer]`` table gives the design parameters.

    Returns
    -------
    design : RobotObserverDesign
    seconds : float
        Design time (0.0 when cached).

    Raises
    ------
    UIOConditionError, InfeasibleLMIError, MissingMeasurementError, SolverError
        From :func:`coopdiag.observers.design_robot_observer` (e.g. the paper's outputs).
    """
    o = scenario.observer
    key: tuple[Hashable, ...] = (
        model_key(model),
        C.shape,
        C.tobytes(),
        o.sigma,
        o.mu,
        o.decay,
        None if o.poles is None else tuple(o.poles),
        o.n_phi,
        o.phidot_max,
    )
    from coopdiag.observers import design_robot_observer

    if key in _DESIGN_CACHE:
        return _DESIGN_CACHE[key], 0.0
    t0 = _time.perf_counter()
    design = design_robot_observer(
        model,
        C,
        sigma=o.sigma,
        mu=o.mu,
        decay=o.decay,
        poles=None if o.poles is None else np.asarray(o.poles, dtype=np.float64),
        n_phi=o.n_phi,
        phidot_max=o.phidot_max,
    )
    seconds = _time.perf_counter() - t0
    _DESIGN_CACHE[key] = design
    return design, seconds


def learning_rate(design: RobotObserverDesign, scenario: Scenario | ObserverConfig) -> FloatArray:
    """The FAFE learning rate ``Psi`` (r, r) of a design, from the ``[observer]`` table.

    ``psi_scaling = "none"``: ``Psi = psi I`` (or ``diag(psi)``). ``"normalized"``:
    ``Psi = diag(psi)^(1/2) H^-1 diag(psi)^(1/2)`` with
    ``H = mean over phi of N(phi)^T P N(phi)``, ``N(phi) = E B(phi)`` (the mean is taken on
    a uniform grid of 16 headings, exact for these second-order trigonometric polynomials).

    Parameters
    ----------
    design : RobotObserverDesign
    scenario : Scenario or ObserverConfig
        A scenario, or its (or a team file's) ``[observer]`` table.

    Returns
    -------
    ndarray, shape (r, r)
        Symmetric positive definite.
    """
    o = scenario if isinstance(scenario, ObserverConfig) else scenario.observer
    r = int(np.asarray(design.EB0).shape[1])
    psi = np.asarray(o.psi, dtype=np.float64) * np.ones(r)
    if o.psi_scaling == "none":
        return np.diag(psi)
    phis = 2.0 * np.pi * np.arange(16) / 16
    P = np.asarray(design.P, dtype=np.float64)
    H = np.zeros((r, r))
    for ph in phis:
        N = design.EB0 + np.cos(ph) * design.EBc + np.sin(ph) * design.EBs
        H += N.T @ P @ N
    H /= phis.size
    Hinv = np.linalg.inv(0.5 * (H + H.T))
    sq = np.sqrt(psi)
    out = sq[:, None] * Hinv * sq[None, :]
    return np.asarray(0.5 * (out + out.T), dtype=np.float64)
