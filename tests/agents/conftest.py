"""Fixtures of the agent tests: short recorded runs of the paper scenario (built once)."""

from __future__ import annotations

from typing import Any

import pytest


def paper_log(duration: float, fault_at: float | None, seed: int = 0) -> tuple[Any, Any]:
    """(log, team) of the paper scenario shortened to ``duration`` s, its fault (5 N m on
    robot 0's actuator 0) moved to ``fault_at`` (None: fault-free)."""
    from coopdiag.io.logs.bag_writer import recording_team
    from coopdiag.simulation.engine import simulate
    from coopdiag.simulation.recording import record
    from coopdiag.simulation.scenario import Scenario

    faults = [] if fault_at is None else [
        {"robot": 0, "actuator": 0, "kind": "abrupt", "magnitude": 5.0, "start": fault_at}]
    sc = Scenario.paper().with_overrides({"simulation.duration": duration, "faults": faults})
    res = simulate(sc, seed=seed)
    return record(res), recording_team(sc)


@pytest.fixture(scope="session")
def short_paper() -> tuple[Any, Any]:
    """8 s of the fault-free paper scenario."""
    return paper_log(8.0, None)
