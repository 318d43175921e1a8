"""A small synthetic SimulationResult for the io writers (independent of the engine)."""

from __future__ import annotations

import numpy as np
import pytest

from coopdiag.simulation.result import SimulationResult
from coopdiag.simulation.scenario import Scenario


def make_result(*, T: int = 30, K: int = 6, seed: int = 7) -> SimulationResult:
    """Random arrays with the contract's shapes: R = 3 robots, n = p = 6, r = 3, a = 3."""
    rng = np.random.default_rng(seed)
    R, n, r, a = 3, 6, 3, 3
    pairs = np.array(
        [(b, a + i) for b in range(a) for i in range(R)]
        + [(a + i, a + j) for i in range(R) for j in range(i + 1, R)],
        dtype=np.int64,
    )
    ranges = rng.uniform(1.0, 9.0, (K, pairs.shape[0]))
    ranges[2, 4] = np.nan  # a dropout
    fault = np.zeros((T, R, r))
    fault[T // 2 :, 0, 0] = 5.0
    alarm = np.zeros((T, R), dtype=bool)
    alarm[T // 2 + 2 :, 0] = True
    conv = np.ones((K, R), dtype=bool)
    conv[3, 1] = False
    fix = rng.normal(size=(K, R, 2))
    fix[3, 1] = np.nan
    return SimulationResult(
        time=np.arange(T) * 0.1,
        state=rng.normal(size=(T, R, n)),
        estimate=rng.normal(size=(T, R, n)),
        reference=rng.normal(size=(T, R, n)),
        output=rng.normal(size=(T, R, n)),
        input=rng.normal(size=(T, R, r)),
        fault=fault,
        fault_estimate=rng.normal(size=(T, R, r)),
        residual=np.abs(rng.normal(size=(T, R))),
        threshold=np.array([1.0, 1.5, 2.0]),
        alarm=alarm,
        fix_time=np.arange(K) * 0.5,
        fix_position=fix,
        fix_true=rng.normal(size=(K, R, 2)),
        fix_converged=conv,
        ranges=ranges,
        pairs=pairs,
        beacons=np.array([[0.0, 0.0], [5.0, 8.0], [10.0, 0.0]]),
        state_names=("xQ", "yQ", "phi", "xQ_dot", "yQ_dot", "phi_dot"),
        output_names=("xQ", "yQ", "phi", "xQ_dot", "yQ_dot", "phi_dot"),
        input_names=("tau1", "tau2", "tau3"),
        scenario=Scenario.paper().with_overrides({"simulation.duration": 3.0}),
        seed=seed,
        wall_time_s=0.25,
    )


@pytest.fixture
def synthetic_result() -> SimulationResult:
    return make_result()


@pytest.fixture
def result_factory():
    return make_result
