"""The online diagnoser against the offline pipeline, fed the same samples."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from coopdiag.agents.diagnoser import OnlineDiagnoser
from coopdiag.logs.pipeline import diagnose_log
from coopdiag.logs.signals import hold_commands, model_for, observer_outputs_for


@pytest.fixture(scope="module")
def faulty_short(make_paper_log: Callable[..., tuple[Any, Any]]) -> tuple[Any, Any, Any]:
    log, team = make_paper_log(14.0, 12.0)
    return log, team, diagnose_log(log, team)


@pytest.mark.parametrize("robot", [0, 1])
def test_online_samples_reproduce_the_pipeline(faulty_short: tuple[Any, Any, Any],
                                               robot: int) -> None:
    log, team, dg = faulty_short
    fusion = dg.fusion
    model = model_for(team.robots[robot].model)
    y, _ = observer_outputs_for(model, log.streams[robot], fusion, robot)
    held = hold_commands(log.streams[robot].commands, model, fusion.time,
                         team.diagnosis.command_timeout, "r")
    valid = held.fresh & fusion.localized[:, robot] & np.all(np.isfinite(y), axis=1)
    dt = float(np.median(np.diff(fusion.time)))
    d = OnlineDiagnoser(model, team, dt, "r")
    fh = np.full((fusion.time.size, model.n_inputs), np.nan)
    rf = np.zeros(fusion.time.size)
    alarm = np.zeros(fusion.time.size, dtype=bool)
    fal = np.zeros((fusion.time.size, model.n_inputs), dtype=bool)
    for k, t in enumerate(fusion.time):
        d.sample(float(t), np.nan_to_num(y[k]), np.nan_to_num(held.values[k]), bool(valid[k]))
        fh[k], rf[k], alarm[k], fal[k] = d.f_hat, d.rf, d.alarm, d.fault_alarm
    np.testing.assert_allclose(fh, dg.fault_estimate[:, robot], rtol=0, atol=1e-9)
    ok = np.isfinite(dg.residual[:, robot])
    np.testing.assert_allclose(rf[ok], dg.residual[ok, robot], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(alarm, dg.alarm[:, robot])
    np.testing.assert_array_equal(fal, dg.fault_alarm[:, robot])
    if robot == 0:  # the faulty one: detected, actuator 0
        assert alarm.any() and fal[:, 0].any() and not fal[:, 1:].any()
    else:
        assert not alarm.any() and not fal.any()
