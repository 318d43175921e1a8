"""What ``coopdiag analyze`` computes for a scenario, as data (the CLI prints the tables).

:func:`analyze_scenario` gives, for each group of robots of one model
(:func:`coopdiag.simulation.inspection.model_groups`): the observability of every output set
of the model registry over the angular-rate grid, the paper's subsystem split (Kalman
decomposition (5)-(8) with the paper's outputs at ``phi_dot = 0``) and the UIO (16)-(17) and
FAFE (19)-(23) existence conditions per output set; and for the team at t = 0 its
localizability from the ranges within communication range (no beacons: not localizable).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from coopdiag.analysis import kalman_decomposition, observability, robot_observability
from coopdiag.analysis.localizability import LocalizabilityReport, localizability
from coopdiag.analysis.lpv import DEFAULT_PHIDOT_GRID, LPVObservabilityReport
from coopdiag.models.registry import output_sets
from coopdiag.observers.robot import ObserverConditions, observer_conditions
from coopdiag.simulation.inspection import initial_positions, initial_range_pairs, model_groups
from coopdiag.simulation.scenario import Scenario
from coopdiag.workflows._checks import check_scenario

__all__ = [
    "LocalizabilityAnalysis",
    "ModelGroupAnalysis",
    "OutputSetAnalysis",
    "ScenarioAnalysis",
    "SubsystemSplit",
    "analyze_scenario",
]


@dataclass(frozen=True)
class OutputSetAnalysis:
    """One output set of a robot model: its observability and the observers' conditions.

    Attributes
    ----------
    name, description : str
        The set's name and what it measures (:func:`coopdiag.models.registry.output_sets`).
    observability : LPVObservabilityReport
        Rank of the observability matrix over the angular-rate grid (worst case).
    observers : ObserverConditions
        UIO and FAFE existence with this set (:func:`coopdiag.observers.observer_conditions`
        with the scenario's ``[observer]`` parameters).
    """

    name: str
    description: str
    observability: LPVObservabilityReport
    observers: ObserverConditions


@dataclass(frozen=True)
class SubsystemSplit:
    """The paper's split of a robot's states by the Kalman decomposition (5)-(8).

    Attributes
    ----------
    observable_states, unobservable_states : tuple of str
        ``x1`` and ``x2`` (state names; ``z<i>`` when the decomposition mixes states).
    observable_rank, n_observable : int
        Rank of the observability matrix of ``(A11, C1)`` and its size.
    unobservable_modes : ndarray
        Eigenvalues of the unobservable part (integrators).
    """

    observable_states: tuple[str, ...]
    unobservable_states: tuple[str, ...]
    observable_rank: int
    n_observable: int
    unobservable_modes: NDArray[np.complex128]


@dataclass(frozen=True)
class ModelGroupAnalysis:
    """The robots of one model.

    Attributes
    ----------
    label : str
        The model group's label.
    robots : tuple of int
        Its robots (0-based).
    output_sets : tuple of OutputSetAnalysis
        One per output set of the model, in the registry's order.
    split : SubsystemSplit
    """

    label: str
    robots: tuple[int, ...]
    output_sets: tuple[OutputSetAnalysis, ...]
    split: SubsystemSplit


@dataclass(frozen=True)
class LocalizabilityAnalysis:
    """The team at t = 0 from the ranges within communication range.

    Attributes
    ----------
    n_robots : int
    beacons : ndarray, shape (b, 2)
    pairs : ndarray, shape (m, 2)
        Range equations.
    range_m : float
        Communication range.
    report : LocalizabilityReport or None
        None without beacons (then the ranges fix the team only up to a rigid motion).
    """

    n_robots: int
    beacons: NDArray[np.float64]
    pairs: NDArray[np.int64]
    range_m: float
    report: LocalizabilityReport | None


@dataclass(frozen=True)
class ScenarioAnalysis:
    """What :func:`analyze_scenario` found.

    Attributes
    ----------
    outputs : str
        The scenario's output set (``[sensors] outputs``).
    phidot_range : (float, float)
        The angular rates (rad/s) the observability is checked over.
    groups : tuple of ModelGroupAnalysis
    localizability : LocalizabilityAnalysis
    """

    outputs: str
    phidot_range: tuple[float, float]
    groups: tuple[ModelGroupAnalysis, ...]
    localizability: LocalizabilityAnalysis


def _split(model_names: list[str], A: NDArray[np.float64], B: NDArray[np.float64],
           C: NDArray[np.float64]) -> SubsystemSplit:
    kd = kalman_decomposition(A, B, C)
    r = kd.n_observable
    if kd.permutation is not None:
        x1 = [model_names[i] for i in kd.permutation[:r]]
        x2 = [model_names[i] for i in kd.permutation[r:]]
    else:
        x1, x2 = [f"z{i}" for i in range(r)], [f"z{i}" for i in range(r, len(model_names))]
    sub = observability(kd.A11, kd.C1)
    return SubsystemSplit(tuple(x1), tuple(x2), int(sub.rank), int(sub.n),
                          np.asarray(kd.report.unobservable_modes, dtype=complex))


def _localizability(scenario: Scenario) -> LocalizabilityAnalysis:
    pos = initial_positions(scenario)
    beacons, pairs = initial_range_pairs(scenario, pos)
    n = int(pos.shape[0])
    rep = None
    if beacons.shape[0]:
        sigma = float(scenario.ranging.sigma)
        rep = localizability(beacons, n, pairs, positions=pos,
                             sigma=sigma if sigma > 0 else None)
    return LocalizabilityAnalysis(n, beacons, pairs, float(scenario.communication.range), rep)


def analyze_scenario(scenario: Scenario) -> ScenarioAnalysis:
    """Observability, subsystem split, localizability and UIO/FAFE existence of a scenario.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    ScenarioAnalysis

    Raises
    ------
    ArgumentError
        ``scenario`` is not a Scenario (e.g. a path: read it with :func:`load_scenario`).
    """
    ob = check_scenario(scenario).observer
    groups = []
    for label, model, robots in model_groups(scenario):
        sets = tuple(
            OutputSetAnalysis(
                name, desc, robot_observability(model, C),
                observer_conditions(model, C, sigma=ob.sigma, mu=ob.mu, decay=ob.decay,
                                    n_phi=ob.n_phi, phidot_max=ob.phidot_max))
            for name, desc, C in output_sets(model))
        split = _split(list(model.state_names), model.A(0.0), model.B(0.0), model.C_paper)
        groups.append(ModelGroupAnalysis(label, tuple(robots), sets, split))
    return ScenarioAnalysis(str(scenario.sensors.outputs),
                            (float(min(DEFAULT_PHIDOT_GRID)), float(max(DEFAULT_PHIDOT_GRID))),
                            tuple(groups), _localizability(scenario))
