"""Issue 11's equivalence targets, offline and deterministic: agents vs the centralized path.

The paper scenario shortened to 14 s with its fault (5 N m on robot 0's actuator 0) at
12 s: the centralized estimator initializes over its first 6 s, the diagnosis arms 5 s
later, so the fault comes once both paths are diagnosing.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from coopdiag.agents import AgentRunResult, run_agents
from coopdiag.logs.pipeline import diagnose_log

DURATION, FAULT_AT = 14.0, 12.0
RANGING_PERIOD = 0.1  # the scenario's 10 Hz


@pytest.fixture(scope="module")
def faulty(make_paper_log: Callable[..., tuple[Any, Any]]) -> tuple[Any, Any, Any]:
    log, team = make_paper_log(DURATION, FAULT_AT)
    return log, team, diagnose_log(log, team)


def _rms(pose: np.ndarray, truth: np.ndarray, sel: np.ndarray) -> float:
    e = np.hypot(pose[..., 0] - truth[..., 0], pose[..., 1] - truth[..., 1])
    return float(np.sqrt(np.mean(e[sel] ** 2)))


def _check_detection(res: AgentRunResult, central_t: float, tol: float) -> None:
    t0 = res.first_alarm(0)
    assert t0 is not None and abs(t0 - central_t) <= tol
    assert res.isolated(0) == (0,)
    assert res.first_alarm(1) is None and res.first_alarm(2) is None


def test_no_network_faults_match_the_centralized_diagnosis(faulty: tuple[Any, Any, Any]
                                                           ) -> None:
    log, team, dg = faulty
    f = dg.findings[0]
    assert f.detected and [a.actuator for a in f.faults] == [0]
    res = run_agents(log, team)
    _check_detection(res, float(f.first_alarm), RANGING_PERIOD)
    # position error after start-up, where the centralized estimator is localized
    fu = dg.fusion
    sel = fu.localized & (fu.time[:, None] >= fu.time[0] + team.diagnosis.startup)
    central = _rms(fu.pose_causal, dg.truth, sel)
    k = np.searchsorted(res.time, fu.time - 1e-9)
    ours = _rms(res.pose[k], res.truth[k], sel)
    assert ours <= 1.2 * central, (ours, central)


def test_loss_and_delay_still_detect_and_isolate(faulty: tuple[Any, Any, Any]) -> None:
    log, team, dg = faulty
    res = run_agents(log, team, loss=0.2, delay_s=0.1, seed=1)
    assert res.network["lost"] > 0
    _check_detection(res, float(dg.findings[0].first_alarm), RANGING_PERIOD)


def test_fault_free_with_loss_and_delay_raises_no_alarm(
        make_paper_log: Callable[..., tuple[Any, Any]]) -> None:
    log, team = make_paper_log(DURATION, None)
    res = run_agents(log, team, loss=0.2, delay_s=0.1, seed=2)
    assert all(not o for o in res.onsets)
    assert not res.alarm.any() and not res.fault_alarm.any()
    assert res.trusted[res.time > 2.0].all()
