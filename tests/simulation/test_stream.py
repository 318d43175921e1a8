"""Streaming a run to disk in chunks (coopdiag.simulation.stream): same numbers as in memory."""

from __future__ import annotations

import json

import numpy as np
import pytest

from coopdiag.errors import ArgumentError
from coopdiag.io.atomic import OutputTransaction
from coopdiag.simulation import team_scenario
from coopdiag.simulation.engine import EngineOptions, simulate
from coopdiag.simulation.stream import SERIES_MANIFEST

ARRAYS = ("time", "state", "estimate", "reference", "output", "input", "fault",
          "fault_estimate", "residual", "alarm", "fault_alarm", "fix_time", "fix_position",
          "fix_true", "fix_converged", "fix_status", "ranges", "threshold", "fault_threshold")


@pytest.fixture(scope="module")
def team():
    # 6 robots, a fault on robot 4 (not in the first chunk of robots), noisy, with latency
    return team_scenario(7, duration=3.0, overrides={
        "disturbance.noise_std": 0.3, "communication.latency": 0.03,
        "faults": [{"robot": 4, "actuator": 1, "start": 1.0, "magnitude": 3.0}],
        "diagnosis.startup": 0.5})


@pytest.fixture(scope="module")
def in_memory(team):
    return simulate(team)


def _same(a, b, names=ARRAYS):
    for name in names:
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=name)
        assert np.asarray(x).dtype == np.asarray(y).dtype, name


@pytest.mark.parametrize(("engine", "chunk_values"),
                         [("numba", 1), ("numba", 97), ("numba", 10_000), ("numpy", 97)])
def test_a_streamed_run_equals_the_in_memory_run(team, in_memory, tmp_path, engine,
                                                 chunk_values):
    # tiny chunks: many time chunks (1 value: one sample per chunk) and chunks of two
    # robots in the assembly and the metrics; 10 000: one chunk of time
    ref = in_memory if engine == "numba" else simulate(team, engine="numpy")
    opts = EngineOptions(chunk_values=chunk_values)
    with OutputTransaction(tmp_path / "run") as tx:
        res = simulate(team, engine=engine, options=opts, stream=tx)
    assert isinstance(res.state, np.memmap)
    _same(ref, res)
    assert res.notes == ref.notes
    assert res.metrics(chunk_values=chunk_values) == ref.metrics()
    man = json.loads((tmp_path / "run" / SERIES_MANIFEST).read_text())
    assert man["samples"] == ref.time.size and man["robots"] == 7
    state = np.load(tmp_path / "run" / "state.npy")
    np.testing.assert_array_equal(state[: ref.time.size], ref.state)
    assert man["files"]["state.npy"]["shape"] == list(state.shape)


def test_metrics_in_chunks_of_robots_equal_one_pass(in_memory, tmp_path):
    # the merge of per-chunk metrics (diagnosis.metrics.merge_robot_metrics)
    with OutputTransaction(tmp_path / "run") as tx:
        res = simulate(in_memory.scenario, stream=tx)
    whole = in_memory.metrics()
    for values in (1, 2 * res.state[:, 0].size + 1, 10**9):
        assert res.metrics(chunk_values=values) == whole
    assert whole["fault_detected"] is True  # the fault keys come from robot 4's chunk


def test_nominal_thresholds_are_calibrated_on_a_streamed_nominal_run(team, tmp_path):
    sc = team.with_overrides({"diagnosis.threshold": "nominal",
                              "diagnosis.fault_threshold": "nominal"})
    ref = simulate(sc)
    with OutputTransaction(tmp_path / "run") as tx:
        res = simulate(sc, options=EngineOptions(chunk_values=50), stream=tx)
    _same(ref, res, ("threshold", "fault_threshold", "alarm", "fault_alarm"))
    names = sorted(p.name for p in (tmp_path / "run").iterdir())
    assert not any(n.startswith("nominal") for n in names)  # calibration files removed
    assert "alarm.npy" in names and "state.npy" in names


def test_a_run_that_fails_leaves_nothing(team, tmp_path, monkeypatch):
    from coopdiag.simulation import _store

    calls = {"n": 0}
    real = _store.Store.flush

    def failing(self, fixes):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        real(self, fixes)

    monkeypatch.setattr(_store.Store, "flush", failing)
    with pytest.raises(KeyboardInterrupt), \
            OutputTransaction(tmp_path / "run") as tx:
        simulate(team, options=EngineOptions(chunk_values=60), stream=tx)
    assert calls["n"] == 3
    assert list(tmp_path.iterdir()) == []  # no target, no staging folder


def test_a_diverging_streamed_run_equals_the_in_memory_one(team, tmp_path):
    sc = team.with_overrides({"faults": [{"robot": 2, "actuator": 0, "start": 0.5,
                                          "magnitude": 1e300}]})
    ref = simulate(sc)
    assert any(n.startswith("diverged") for n in ref.notes)
    with OutputTransaction(tmp_path / "run") as tx:
        res = simulate(sc, options=EngineOptions(chunk_values=40), stream=tx)
    _same(ref, res)
    assert res.notes == ref.notes


def test_bad_stream_arguments(team, tmp_path):
    for path in (str(tmp_path), tmp_path):  # a Path has an open() too: still refused
        with pytest.raises(ArgumentError, match="OutputTransaction"):
            simulate(team, stream=path)  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match="open"):
        simulate(team, stream=42)  # type: ignore[arg-type]
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")

    class Full:
        def open(self):
            return tmp_path / "full"

    with pytest.raises(ArgumentError, match="not an empty directory"):
        simulate(team, stream=Full())
    with pytest.raises(ArgumentError, match="chunk_values"):
        EngineOptions(chunk_values=0)


def test_bad_engine_and_seed_raise_argument_error(team):
    with pytest.raises(ArgumentError, match="engine"):
        simulate(team, engine="bad")  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match="seed"):
        simulate(team, seed=-1)
    with pytest.raises(ArgumentError, match="options"):
        simulate(team, options={})  # type: ignore[arg-type]
