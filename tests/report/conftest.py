"""A small, plausible synthetic run (circles, a fault at half time) for the figures."""

from __future__ import annotations

import numpy as np
import pytest

from coopdiag.simulation.result import SimulationResult
from coopdiag.simulation.scenario import Scenario


def make_run(*, faulty: bool = True, seed: int = 0, T: int = 200, R: int = 3) -> SimulationResult:
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 20.0, T)
    w = 2 * np.pi / 20.0
    phase = 2 * np.pi * np.arange(R) / R
    ang = w * t[:, None] + phase[None, :]
    ref = np.zeros((T, R, 6))
    ref[:, :, 0] = 5 + 4 * np.cos(ang)
    ref[:, :, 1] = 3.5 + 4 * np.sin(ang)
    ref[:, :, 2] = ang
    ref[:, :, 3] = -4 * w * np.sin(ang)
    ref[:, :, 4] = 4 * w * np.cos(ang)
    ref[:, :, 5] = w
    state = ref + rng.normal(0, 0.02, ref.shape)
    fault = np.zeros((T, R, 3))
    fh = rng.normal(0, 0.01, (T, R, 3))
    residual = np.abs(rng.normal(0.1, 0.02, (T, R)))
    if faulty:
        on = t >= 10.0
        fault[on, 0, 0] = 5.0
        fh[on, 0, 0] += 5.0 * (1 - np.exp(-(t[on] - 10.0)))
        state[on, 0, 0] += 0.3 * (t[on] - 10.0)
        residual[on, 0] += 2.0
    alarm = residual > 1.0
    K = 40
    kf = np.linspace(0, T - 1, K).astype(int)
    beacons = np.array([[0.0, 0.0], [5.0, 8.0], [10.0, 0.0]])
    fix_true = state[kf, :, :2]
    fix = fix_true + rng.normal(0, 0.05, fix_true.shape)
    nodes = np.concatenate([np.broadcast_to(beacons, (K, 3, 2)), fix_true], axis=1)
    pairs = np.array([(b, 3 + i) for b in range(3) for i in range(R)]
                     + [(3 + i, 3 + j) for i in range(R) for j in range(i + 1, R)])
    ranges = np.linalg.norm(nodes[:, pairs[:, 0]] - nodes[:, pairs[:, 1]], axis=-1)
    ranges[5, 0] = np.nan
    names = ("xQ", "yQ", "phi", "xQ_dot", "yQ_dot", "phi_dot")
    sc = Scenario.paper().with_overrides({"simulation.duration": 20.0,
                                          "faults.0.start": 10.0})  # as the data above
    if not faulty:
        sc = sc.nominal()
    return SimulationResult(
        time=t, state=state, estimate=state + rng.normal(0, 0.01, state.shape),
        reference=ref, output=state.copy(), input=rng.normal(size=(T, R, 3)),
        fault=fault, fault_estimate=fh, residual=residual, threshold=np.full(R, 1.0),
        alarm=alarm, fix_time=t[kf], fix_position=fix, fix_true=fix_true,
        fix_converged=np.ones((K, R), dtype=bool), ranges=ranges, pairs=pairs,
        beacons=beacons, state_names=names, output_names=names,
        input_names=("tau1", "tau2", "tau3"), scenario=sc, seed=seed, wall_time_s=0.5,
    )


@pytest.fixture
def faulty_run() -> SimulationResult:
    return make_run(faulty=True)


@pytest.fixture
def demo_runs() -> dict[str, SimulationResult]:
    return {"nominal": make_run(faulty=False, seed=1), "faulty": make_run(seed=2),
            "faulty_ftc": make_run(seed=3)}


@pytest.fixture
def team_run() -> SimulationResult:
    """12 robots: 3 beacons x 12 robots + 66 robot pairs = 102 range pairs."""
    return make_run(R=12)
