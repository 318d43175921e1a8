"""The fault-kind registry: one table of fault kinds, used by every consumer.

A toy kind registered here (and removed after) runs a simulation, is graded by the metrics
and the paper's targets, and is sampled by a Monte-Carlo campaign, with no other change;
an unknown kind raises everywhere instead of falling back to another kind.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from coopdiag import cli
from coopdiag.diagnosis.fault_kinds import (
    FaultKind,
    FaultShape,
    fault_kind,
    fault_kind_names,
    register_fault_kind,
    unregister_fault_kind,
)
from coopdiag.errors import ArgumentError, ScenarioError
from coopdiag.io.scenario_file import scenario_to_toml
from coopdiag.report.targets import targets_for_run
from coopdiag.simulation.engine import simulate
from coopdiag.simulation.montecarlo import FaultSampling, campaign_run, sample_runs
from coopdiag.simulation.profiles import fault_profile
from coopdiag.simulation.scenario import FaultConfig, Scenario


def _raised_cosine(tau: np.ndarray, w: FaultShape) -> np.ndarray:
    return 0.5 * (1.0 - np.cos(np.pi * np.minimum(tau / w.ramp_time, 1.0)))


@pytest.fixture
def smooth() -> Iterator[FaultKind]:
    kind = register_fault_kind(FaultKind("smooth", _raised_cosine,
                                         "a toy kind: a raised-cosine rise over ramp_time"))
    try:
        yield kind
    finally:
        unregister_fault_kind("smooth")
    assert "smooth" not in fault_kind_names()


def test_builtin_kinds_in_order() -> None:
    assert fault_kind_names()[:3] == ("abrupt", "ramp", "intermittent")
    assert [fault_kind(k).settle_target for k in fault_kind_names()[:3]] == [
        "the onset", None, "each on-phase"]


@pytest.mark.parametrize(("kind", "truth"), [
    # hand values at t = 0.5, 1.25, 2.5, 3.25, 4.5 for start 1, ramp_time 2, period 2, duty 0.25
    ("abrupt", [0.0, 3.0, 3.0, 3.0, 3.0]),
    ("ramp", [0.0, 0.375, 2.25, 3.0, 3.0]),
    ("intermittent", [0.0, 3.0, 0.0, 3.0, 0.0]),
])
def test_profiles_are_the_registry_shapes(kind: str, truth: list[float]) -> None:
    f = FaultConfig(kind=kind, magnitude=3.0, start=1.0, ramp_time=2.0, period=2.0, duty=0.25)
    np.testing.assert_allclose(fault_profile(f, [0.5, 1.25, 2.5, 3.25, 4.5]), truth, atol=1e-15)


def test_an_unknown_kind_raises_everywhere() -> None:
    with pytest.raises(ArgumentError, match=r"'smooth'.*register_fault_kind"):
        fault_kind("smooth")
    with pytest.raises((ScenarioError, ValueError), match="abrupt"):
        FaultConfig(kind="smooth")
    with pytest.raises(ScenarioError, match=r'faults\.0\.kind: "smooth"'):
        Scenario.paper().with_overrides({"faults.0.kind": "smooth"})
    # an unvalidated config does not fall back to the intermittent square wave
    bypass = FaultConfig.model_construct(kind="smooth", magnitude=1.0, start=0.0, end=None,
                                         ramp_time=1.0, period=1.0, duty=0.5)
    with pytest.raises(ArgumentError, match="smooth"):
        fault_profile(bypass, [0.0, 1.0])
    with pytest.raises(ArgumentError, match="smooth"):
        targets_for_run([bypass], fault_tolerant=False)
    with pytest.raises(ArgumentError, match="smooth"):
        FaultSampling(kinds=("smooth",))


def test_a_registered_kind_runs_everywhere(smooth: FaultKind) -> None:
    fault = {"robot": 0, "actuator": 1, "kind": "smooth", "magnitude": 4.0, "start": 1.0,
             "ramp_time": 0.5}
    sc = Scenario.paper().with_overrides({"simulation.duration": 3.0, "faults": [fault]})
    res = simulate(sc, seed=0)
    # the injected fault is the toy's profile (independent formula), on its channel only
    t = res.time
    tau = np.clip((t - 1.0) / 0.5, 0.0, 1.0)
    truth = np.where(t >= 1.0, 4.0 * 0.5 * (1.0 - np.cos(np.pi * tau)), 0.0)
    np.testing.assert_allclose(res.fault[:, 0, 1], truth, atol=1e-12)
    assert not res.fault[:, :, [0, 2]].any() and not res.fault[:, 1:].any()
    entry = res.metrics()["faults"][0]
    assert entry["kind"] == "smooth" and entry["detected"]
    # the default size estimate is the level after settling: the magnitude, within 10 %
    assert entry["size_estimate"] == pytest.approx(4.0, rel=0.1)
    targets = targets_for_run(sc.faults, fault_tolerant=False, duration=3.0)
    assert any(tg.key == "faults[0].settle_5pct_s" and "the onset" in tg.description
               for tg in targets)
    # a Monte-Carlo campaign samples it and runs it
    specs = sample_runs(20, n_robots=3, n_actuators=3, duration=3.0, seed=3,
                        sampling=FaultSampling(kinds=("smooth",), onset_fraction=(0.3, 0.4)))
    faulty = [s for s in specs if s.faulty]
    assert faulty and {s.kind for s in faulty} == {"smooth"}
    row = campaign_run(sc, faulty[0])
    assert row["faulty"] and row["fault_detected"]


def test_the_campaign_command_samples_the_kinds_given(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    from coopdiag.simulation import montecarlo

    seen: list[Any] = []

    def run(fn: Any, specs: Any, *, done: Any = (), on_row: Any, **kw: Any) -> int:
        seen.extend(specs)
        return 0

    monkeypatch.setattr(montecarlo, "run_campaign", run)
    scenario = tmp_path / "s.toml"
    scenario.write_text(scenario_to_toml(Scenario.paper()))
    args = ["campaign", str(scenario), "--runs", "40", "--fault-free-share", "0"]
    assert cli.main([*args, "--out", str(tmp_path / "d"), "--fault-kinds", "tank"]) == 2
    assert '--fault-kinds tank: expected distinct names among "abrupt"' in capsys.readouterr().err
    kinds = ["--fault-kinds", "ramp,intermittent"]
    assert cli.main([*args, "--out", str(tmp_path / "a"), *kinds]) == 0
    assert {s.kind for s in seen} == {"ramp", "intermittent"}
    identity = json.loads((tmp_path / "a" / "campaign.json").read_text())
    assert "intermittent" in json.dumps(identity)
    seen.clear()
    assert cli.main([*args, "--out", str(tmp_path / "b")]) == 0  # the default: abrupt only
    assert {s.kind for s in seen} == {"abrupt"}
