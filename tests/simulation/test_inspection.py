"""The team at t = 0 (what coopdiag analyze prints): positions, range pairs, model groups."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from coopdiag.simulation.inspection import (
    initial_positions,
    initial_range_pairs,
    model_groups,
    shared_actuators,
)
from coopdiag.simulation.scenario import Scenario


@pytest.mark.parametrize("comm_range", [3.0, 8.0, 100.0])
def test_range_pairs_are_the_brute_force_ones(comm_range: float) -> None:
    s = Scenario.paper().with_overrides({"communication.range": comm_range})
    pos = initial_positions(s)
    beacons, pairs = initial_range_pairs(s, pos)
    nodes = np.vstack([beacons, pos])
    a = beacons.shape[0]
    # independent truth: every node pair within range, beacon-beacon pairs excluded
    truth = {(i, j) for i, j in itertools.combinations(range(nodes.shape[0]), 2)
             if j >= a and np.linalg.norm(nodes[i] - nodes[j]) <= comm_range}
    assert {tuple(sorted(map(int, p))) for p in pairs} == truth


def test_initial_positions_take_initial_state_over_reference() -> None:
    s = Scenario.paper()
    pos = initial_positions(s)
    assert pos.shape == (s.n_robots, 2)
    x0 = [1.25, -0.5, 0.0, 0.0, 0.0, 0.0]
    moved = s.with_overrides({"robots.1.initial_state": x0})
    np.testing.assert_array_equal(initial_positions(moved)[1], [1.25, -0.5])
    np.testing.assert_array_equal(initial_positions(moved)[0], pos[0])


def test_model_groups_and_shared_actuators() -> None:
    s = Scenario.paper()
    groups = model_groups(s)
    assert [g[2] for g in groups] == [list(range(s.n_robots))]
    assert groups[0][0] == "omni3 (physical coefficients)"
    # a team mixes models of one size only (scenario validation); here coefficient sets
    mixed = s.with_overrides({"robots.1.coefficients": "paper"})
    assert [(g[0], g[2]) for g in model_groups(mixed)] == [
        ("omni3 (physical coefficients)", [0, 2]), ("omni3 (paper coefficients)", [1])]
    unicycles = s.with_overrides({**{f"robots.{i}.model": "unicycle" for i in range(3)},
                                  "faults": []})
    assert [(g[0], g[2]) for g in model_groups(unicycles)] == [("unicycle", [0, 1, 2])]
    assert shared_actuators(s) == 3 and shared_actuators(unicycles) == 2
