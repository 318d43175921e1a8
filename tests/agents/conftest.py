"""Fixtures of the agent tests: short recorded runs of the paper scenario (built once)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

_CACHE: dict[tuple[float, float | None, int], tuple[Any, Any]] = {}


def paper_log(duration: float, fault_at: float | None, seed: int = 0) -> tuple[Any, Any]:
    """(log, team) of the paper scenario shortened to ``duration`` s, its fault (5 N m on
    robot 0's actuator 0) moved to ``fault_at`` (None: fault-free)."""
    from coopdiag.io.logs.bag_writer import recording_team
    from coopdiag.simulation.engine import simulate
    from coopdiag.simulation.recording import record
    from coopdiag.simulation.scenario import Scenario

    key = (duration, fault_at, seed)
    if key in _CACHE:
        return _CACHE[key]
    faults = [] if fault_at is None else [
        {"robot": 0, "actuator": 0, "kind": "abrupt", "magnitude": 5.0, "start": fault_at}]
    sc = Scenario.paper().with_overrides({"simulation.duration": duration, "faults": faults})
    res = simulate(sc, seed=seed)
    _CACHE[key] = (record(res), recording_team(sc))
    return _CACHE[key]


@pytest.fixture(scope="session")
def make_paper_log() -> Callable[..., tuple[Any, Any]]:
    """:func:`paper_log`, cached over the session."""
    return paper_log


@pytest.fixture(scope="session")
def short_paper() -> tuple[Any, Any]:
    """8 s of the fault-free paper scenario."""
    return paper_log(8.0, None)
