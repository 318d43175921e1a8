"""Campaign sampling and the Dask runner."""

import dataclasses
import math

import pytest

from coopdiag.errors import ArgumentError
from coopdiag.simulation.montecarlo import (
    FaultSampling,
    RunSpec,
    _safe_call,
    run_campaign,
    sample_runs,
)


def test_sampling_is_deterministic_and_prefix_stable() -> None:
    a = sample_runs(50, n_robots=3, n_actuators=3, duration=100.0, seed=7)
    b = sample_runs(50, n_robots=3, n_actuators=3, duration=100.0, seed=7)
    c = sample_runs(80, n_robots=3, n_actuators=3, duration=100.0, seed=7)
    assert a == b
    assert c[:50] == a
    assert sample_runs(50, n_robots=3, n_actuators=3, duration=100.0, seed=8) != a
    assert len({s.seed for s in c}) == 80


def test_sampling_respects_the_distribution() -> None:
    s = FaultSampling(
        fault_free_share=0.25,
        robots=(1,),
        actuators=(0, 2),
        magnitude=(3.0, 4.0),
        onset_fraction=(0.4, 0.5),
        kinds=("abrupt", "ramp"),
    )
    runs = sample_runs(400, n_robots=3, n_actuators=3, duration=100.0, sampling=s, seed=1)
    faulty = [r for r in runs if r.faulty]
    free = [r for r in runs if not r.faulty]
    assert 0.18 < len(free) / len(runs) < 0.32
    assert {r.robot for r in faulty} == {1}
    assert {r.actuator for r in faulty} == {0, 2}
    assert all(3.0 <= abs(r.magnitude) <= 4.0 for r in faulty)
    assert {math.copysign(1, r.magnitude) for r in faulty} == {1.0, -1.0}
    assert all(40.0 <= r.onset <= 50.0 for r in faulty)
    assert {r.kind for r in faulty} == {"abrupt", "ramp"}
    assert all(r.magnitude == 0.0 and math.isnan(r.onset) for r in free)


BAD_SAMPLING = [
    ("fault_free_share", 1.5), ("magnitude", (0.0, 1.0)), ("onset_fraction", (0.5, 1.0)),
    ("kinds", ("sudden",)),
    # the reviewer's (raw ValueError / TypeError before)
    ("magnitude", (1.0,)), ("magnitude", "ab"), ("fault_free_share", "x"),
    # more
    ("fault_free_share", None), ("fault_free_share", True), ("magnitude", (3.0, 1.0)),
    ("magnitude", (1.0, float("inf"))), ("magnitude", ("1", "2")), ("onset_fraction", 0.5),
    ("robots", ()), ("robots", (-1,)), ("robots", (True,)), ("robots", (1.0,)),
    ("robots", 2), ("actuators", ("0",)), ("kinds", ()), ("kinds", "abrupt"),
]


@pytest.mark.parametrize(("field", "value"), BAD_SAMPLING,
                         ids=[f"{f}={v!r}" for f, v in BAD_SAMPLING])
def test_bad_sampling_is_refused(field: str, value: object) -> None:
    # an options object of the Python API: ArgumentError (was ScenarioError), the field named
    with pytest.raises(ArgumentError, match=rf"^FaultSampling\.{field}(\[\d\])?: expected"):
        FaultSampling(**{field: value})  # type: ignore[arg-type]


def test_every_bad_sampling_field_is_reported_at_once() -> None:
    with pytest.raises(ArgumentError) as err:
        FaultSampling(fault_free_share=2.0, kinds=("sudden",))  # type: ignore[arg-type]
    assert "fault_free_share" in str(err.value) and "kinds[0]" in str(err.value)


def test_robots_beyond_the_team_are_refused_when_the_team_is_known() -> None:
    s = FaultSampling(robots=(9,))  # the team size is not known here
    with pytest.raises(ArgumentError, match=r"sampling\.robots: expected indices in 0\.\.2"):
        sample_runs(3, n_robots=3, n_actuators=3, duration=10.0, sampling=s)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"n_runs": 0},
        {"n_runs": True},
        {"n_robots": "3"},
        {"duration": -1.0},
        {"duration": "10"},
        {"seed": -1},
        {"seed": "a"},
        {"sampling": {"kinds": ("abrupt",)}},
        {"sampling": FaultSampling(robots=(5,))},
        {"sampling": FaultSampling(actuators=(3,))},
    ],
)
def test_bad_sample_runs_arguments(kwargs: dict[str, object]) -> None:
    args: dict[str, object] = {"n_runs": 3, "n_robots": 3, "n_actuators": 3, "duration": 10.0}
    args.update(kwargs)
    with pytest.raises(ArgumentError, match=rf"^{next(iter(kwargs))}"):
        sample_runs(**args)  # type: ignore[arg-type]


def _boom(spec: RunSpec) -> dict[str, float]:
    raise RuntimeError(f"run {spec.run_id} failed")


def test_a_failing_run_becomes_a_row() -> None:
    spec = sample_runs(1, n_robots=1, n_actuators=1, duration=1.0)[0]
    row = _safe_call(_boom, spec)
    assert row["run_id"] == 0
    assert row["error"] == "RuntimeError: run 0 failed"


def test_nothing_missing_starts_no_cluster() -> None:
    specs = sample_runs(3, n_robots=1, n_actuators=1, duration=1.0)
    rows: list[dict[str, object]] = []
    # An unreachable scheduler address would fail if a client were created.
    n = run_campaign(
        dataclasses.asdict, specs, done={0, 1, 2}, on_row=rows.append, scheduler="tcp://127.0.0.1:1"
    )
    assert n == 0 and rows == []


def test_local_cluster_runs_only_the_missing() -> None:
    specs = sample_runs(6, n_robots=2, n_actuators=3, duration=10.0, seed=3)
    rows: list[dict[str, object]] = []
    seen: list[tuple[int, int]] = []
    n = run_campaign(
        dataclasses.asdict,
        specs,
        done={1, 4},
        on_row=rows.append,
        n_workers=2,
        progress=lambda k, t: seen.append((k, t)),
    )
    assert n == 4
    assert sorted(r["run_id"] for r in rows) == [0, 2, 3, 5]  # type: ignore[type-var]
    assert all(r["error"] is None for r in rows)
    assert seen[-1] == (4, 4)
