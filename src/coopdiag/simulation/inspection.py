"""What a scenario's team looks like before it runs: model groups, start positions, pairs.

The computations behind ``coopdiag analyze`` and ``coopdiag campaign`` (the CLI only
prints them): robots grouped by model, the positions at t = 0, the range pairs within
communication range and line of sight, and the actuator count every robot shares.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from coopdiag.cooperation.neighborhood import neighbor_pairs
from coopdiag.models.registry import robot_kind
from coopdiag.models.robot import RobotModel
from coopdiag.simulation.scenario import Scenario
from coopdiag.simulation.trajectories import reference_arrays

__all__ = ["initial_positions", "initial_range_pairs", "model_groups", "shared_actuators"]


def model_groups(scenario: Scenario) -> list[tuple[str, RobotModel, list[int]]]:
    """The robots grouped by model and coefficient set, in order of first appearance.

    Returns
    -------
    list of (label, model, robots)
        ``label`` as :meth:`coopdiag.models.registry.RobotKind.label` (``"omni3 (physical
        coefficients)"``), one built model, and the 0-based robot indices.
    """
    groups: dict[str, list[int]] = {}
    first: dict[str, int] = {}
    for i, r in enumerate(scenario.robots):
        label = robot_kind(r.model).label(r.coefficients)
        groups.setdefault(label, []).append(i)
        first.setdefault(label, i)
    return [(label, scenario.robots[first[label]].make_model(), robots)
            for label, robots in groups.items()]


def shared_actuators(scenario: Scenario) -> int:
    """The number of actuators every robot of the team has (the smallest input count)."""
    return min(robot_kind(r.model).n_inputs for r in scenario.robots)


def initial_positions(scenario: Scenario) -> NDArray[np.float64]:
    """Each robot's position at t = 0 (m), shape (R, 2): its ``initial_state`` or its reference."""
    x_ref, _ = reference_arrays([r.reference for r in scenario.robots], np.array([0.0]))
    pos = np.array(x_ref[0, :, :2], dtype=np.float64)
    for i, r in enumerate(scenario.robots):
        if r.initial_state is not None:
            pos[i] = r.initial_state[:2]
    return pos


def initial_range_pairs(
    scenario: Scenario, positions: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The beacons and the range pairs at ``positions`` (within range and line of sight).

    Parameters
    ----------
    scenario : Scenario
    positions : ndarray, shape (R, 2)

    Returns
    -------
    beacons : ndarray, shape (b, 2)
    pairs : ndarray of int64, shape (m, 2)
        Node indices (beacons first, then robots); no beacon-beacon pair.
    """
    beacons = np.array([b.position for b in scenario.beacons], dtype=float).reshape(-1, 2)
    nodes = np.vstack([beacons, positions])
    a = beacons.shape[0]
    obstacles = [np.asarray(o, dtype=float) for o in scenario.communication.obstacles] or None
    pairs = np.asarray(neighbor_pairs(nodes, scenario.communication.range, obstacles))
    pairs = pairs.reshape(-1, 2)
    keep = np.maximum(pairs[:, 0], pairs[:, 1]) >= a  # no beacon-beacon "ranges"
    return beacons, pairs[keep].astype(np.int64)
