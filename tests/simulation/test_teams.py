"""Large-team generator: layout, counts, localizability at t = 0 and over a lap, sparsity."""

import math

import numpy as np
import pytest

import coopdiag
from coopdiag.analysis import localizability
from coopdiag.cooperation import neighbor_pairs
from coopdiag.errors import NotLocalizableError, ScenarioError
from coopdiag.simulation import Scenario, team_layout, team_scenario
from coopdiag.simulation.trajectories import reference_arrays


def positions(s: Scenario, t: float) -> np.ndarray:
    x, _ = reference_arrays([rc.reference for rc in s.robots], np.array([t]))
    return x[0, :, :2]


def range_pairs(s: Scenario, pos: np.ndarray) -> np.ndarray:
    beacons = np.array([b.position for b in s.beacons])
    pairs = neighbor_pairs(np.vstack([beacons, pos]), s.communication.range)
    return pairs[pairs.max(axis=1) >= beacons.shape[0]]  # no beacon-beacon pairs


def test_layout_counts_by_hand():
    # 10 robots -> 4 circles (3, 3, 3, 1) on a 2 x 2 grid of 10 m cells; beacons 3 x 3
    centers, phases, beacons = team_layout(10)
    assert centers.shape == (10, 2) and phases.shape == (10,)
    np.testing.assert_allclose(centers[:3], [[5, 5]] * 3)
    np.testing.assert_allclose(centers[6], [5, 15])  # row-major: circle 2 is on row 1
    np.testing.assert_allclose(centers[9], [15, 15])
    assert len({tuple(c) for c in centers}) == 4
    # the three robots of a circle are 120 degrees apart
    gaps = np.sort(np.mod(phases[3:6] - phases[3], 2 * math.pi))
    np.testing.assert_allclose(gaps, [0, 2 * math.pi / 3, 4 * math.pi / 3], atol=1e-12)
    assert beacons.shape == (9, 2)
    np.testing.assert_allclose(beacons.min(axis=0), [0, 0])
    np.testing.assert_allclose(beacons.max(axis=0), [20, 20])


@pytest.mark.parametrize("n", [1, 3, 7, 30, 100])
def test_scenario_counts_and_references(n):
    s = team_scenario(n, duration=2.0, seed=4)
    assert isinstance(s, Scenario) and s.n_robots == n
    assert s.simulation.seed == 4 and s.simulation.duration == 2.0
    assert all(rc.reference.kind == "circle" and rc.reference.radius == 4.0 for rc in s.robots)
    # the rest is the paper scenario's
    paper = Scenario.paper()
    assert s.observer == paper.observer and s.sensors == paper.sensors
    assert s.ranging.sigma == paper.ranging.sigma and s.faults == []
    assert len(s.beacons) >= 3


@pytest.mark.parametrize("n", [3, 10, 60])
def test_every_robot_localizable_at_start_and_over_a_lap(n):
    s = team_scenario(n)
    beacons = np.array([b.position for b in s.beacons])
    a = beacons.shape[0]
    for t in np.linspace(0.0, 50.0, 9):  # one lap
        pos = positions(s, t)
        pairs = range_pairs(s, pos)
        deg = np.bincount(pairs.ravel(), minlength=a + n)[a:]
        assert deg.min() >= 3, t
        if t == 0.0:  # the rigorous test (rank of the range Jacobian at these positions)
            rep = localizability(beacons, n, pairs, positions=pos)
            assert rep.locally_unique and not rep.unlocalizable


def test_range_pairs_are_sparse():
    # in-range pairs grow like R (each robot has a bounded neighbourhood), not R^2
    per_robot = []
    for n in (30, 300):
        s = team_scenario(n)
        per_robot.append(range_pairs(s, positions(s, 0.0)).shape[0] / n)
    assert max(per_robot) <= 15.0
    s = team_scenario(300)
    assert range_pairs(s, positions(s, 0.0)).shape[0] < 0.1 * 300 * 299 / 2


def test_faults_and_overrides_pass_through():
    f = {"robot": 4, "actuator": 1, "magnitude": 2.0, "start": 1.0}
    s = team_scenario(6, faults=[f], overrides={"ranging.sigma": 0.1})
    assert s.faults[0].robot == 4 and s.faults[0].actuator == 1
    assert s.ranging.sigma == 0.1
    assert coopdiag.team_scenario is team_scenario


def test_bad_input():
    with pytest.raises(NotLocalizableError, match="comm_range"):
        team_scenario(9, comm_range=3.0)
    with pytest.raises(ScenarioError, match="cell"):
        team_scenario(9, cell=8.0)
    with pytest.raises(ScenarioError, match="n_robots"):
        team_scenario(0)
    with pytest.raises(ScenarioError, match="robots_per_circle"):
        team_layout(3, robots_per_circle=0)
    with pytest.raises(ScenarioError, match="beacon_spacing"):
        team_layout(3, beacon_spacing=-1.0)
    with pytest.raises(ScenarioError):  # a rate that is not a multiple of dt
        team_scenario(3, ranging_rate=3.0)
