"""Resource estimates before a run, strict scenario types, meaningless-setting warnings."""

from __future__ import annotations

from pathlib import Path

import pytest

from coopdiag.errors import ArgumentError, ScenarioError
from coopdiag.simulation.engine import simulate
from coopdiag.simulation.limits import estimate_run, format_bytes, scenario_warnings
from coopdiag.simulation.scenario import MAX_SEED, Scenario


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return Scenario.paper()


def test_the_estimate_scales_with_what_the_engine_stores(paper: Scenario) -> None:
    base = estimate_run(paper)
    assert (base.steps, base.robots, base.stored_samples) == (10_000, 3, 10_001)
    assert 3e8 < base.memory_bytes < 1e9  # measured: 429 MB peak RSS (docs/operations.md)
    long = estimate_run(paper.with_overrides({"simulation.duration": 1e6}))
    assert long.steps == 10**8 and long.memory_bytes > 100e9 and long.seconds > 3600
    decimated = estimate_run(paper.with_overrides({"simulation.duration": 1e6,
                                                   "simulation.store_every": 1000}))
    # storage is what decimation cuts (the fix log of 10^7 fixes, ~6.5 GB, stays)
    assert decimated.memory_bytes < long.memory_bytes / 25
    assert decimated.seconds == pytest.approx(long.seconds)
    grid = estimate_run(paper.with_overrides({"observer.n_phi": 200_000}))
    assert grid.seconds > 3600 and grid.memory_bytes > 50e9
    square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    walls = estimate_run(paper.with_overrides({"communication.obstacles": [square] * 10_000}))
    assert walls.obstacle_vertices == 40_000 and walls.seconds > base.seconds + 100
    assert format_bytes(1.5e9) == "1.5 GB"


def test_warnings_for_settings_that_make_a_run_meaningless(paper: Scenario) -> None:
    assert scenario_warnings(paper) == ()
    sc = paper.with_overrides({"simulation.duration": 2.0, "simulation.store_every": 500,
                               "communication.latency": 3.0})
    w = scenario_warnings(sc)
    assert [x.split(" ")[0] for x in w] == ["simulation.store_every", "faults.0.start",
                                            "communication.latency"]
    assert "only t = 0 is stored" in w[0] and "never injected" in w[1]
    short = paper.with_overrides({"faults.0.start": 20.0, "faults.0.end": 20.005})
    assert [x.split(" ")[0] for x in scenario_warnings(short)] == ["faults.0"]
    assert "less than one step" in scenario_warnings(short)[0]
    assert scenario_warnings(short.with_overrides({"faults.0.end": 20.01})) == ()
    res = simulate(sc.with_overrides({"simulation.store_every": 1}))
    assert set(scenario_warnings(sc.with_overrides({"simulation.store_every": 1}))) <= set(
        res.notes)  # the run returns them


@pytest.mark.parametrize(("override", "where"), [
    ({"simulation.dt": "0.01"}, "simulation.dt"),
    ({"ranging.two_way": "yes"}, "ranging.two_way"),
    ({"ranging.two_way": 1}, "ranging.two_way"),
    ({"simulation.seed": 2.0}, "simulation.seed"),
    ({"simulation.seed": MAX_SEED + 1}, "simulation.seed"),
    ({"beacons.0.position": ["0", 1]}, "beacons.0.position.0"),
])
def test_strict_types_refuse_coercion(paper: Scenario, override: dict[str, object],
                                      where: str) -> None:
    with pytest.raises(ScenarioError, match=rf"\n  {where}: "):
        paper.with_overrides(override)


def test_ints_are_still_floats_and_lists_still_pairs(paper: Scenario) -> None:
    sc = paper.with_overrides({"simulation.duration": 50, "beacons.0.position": [1, 2],
                               "simulation.seed": MAX_SEED})
    assert sc.simulation.duration == 50.0 and sc.beacons[0].position == (1.0, 2.0)


@pytest.mark.parametrize(("content", "message"), [
    (b"[simulation]\x00\x01\x02", "a binary file"),
    ("[simulation]\nname = 'caf\xe9'\n".encode("latin-1"), "not UTF-8 text"),
    (b"a = " + b"[" * 5000 + b"]" * 5000, "nested too deeply"),
])
def test_unreadable_scenario_files(tmp_path: Path, content: bytes, message: str) -> None:
    p = tmp_path / "s.toml"
    p.write_bytes(content)
    with pytest.raises(ScenarioError, match=message):
        Scenario.from_toml(p)


def test_an_oversized_scenario_file_is_refused_unread(tmp_path: Path) -> None:
    p = tmp_path / "big.toml"
    p.write_text("# " + "x" * 200)
    with pytest.raises(ScenarioError, match="a scenario file is at most 100 bytes"):
        Scenario.from_toml(p, max_bytes=100)
    with pytest.raises(ArgumentError, match=r"^max_bytes: expected an integer >= 1"):
        Scenario.from_toml(p, max_bytes=0)


@pytest.fixture(scope="module")
def shapes() -> dict[str, Scenario]:
    from coopdiag.simulation.teams import team_scenario

    return {"paper": Scenario.paper(),
            "sparse": team_scenario(30, duration=10.0),
            "dense": team_scenario(30, duration=10.0, comm_range=200.0)}


def test_the_pair_count_is_the_engines(shapes: dict[str, Scenario]) -> None:
    import numpy as np

    from coopdiag.simulation._ranging import setup_ranging
    from coopdiag.simulation.limits import range_pair_count
    from coopdiag.simulation.options import EngineOptions
    from coopdiag.simulation.trajectories import reference_arrays

    for sc in shapes.values():
        x, _ = reference_arrays([r.reference for r in sc.robots], np.array([0.0]))
        rg = setup_ranging(sc, np.array(x[0]), EngineOptions())
        assert range_pair_count(sc) == rg.pairs.shape[0]
    n = len(shapes["dense"].beacons)
    assert range_pair_count(shapes["dense"]) == 30 * 29 // 2 + 30 * n  # everybody in range


def test_the_estimate_follows_the_runs_engine_options(shapes: dict[str, Scenario]) -> None:
    # review 11b F15: the estimate used the default EngineOptions whatever the run's
    import numpy as np

    from coopdiag.simulation._ranging import setup_ranging
    from coopdiag.simulation.limits import range_pair_count
    from coopdiag.simulation.options import EngineOptions
    from coopdiag.simulation.trajectories import reference_arrays

    sc = shapes["sparse"]
    wide = EngineOptions(pair_margin=20.0)
    x, _ = reference_arrays([r.reference for r in sc.robots], np.array([0.0]))
    assert range_pair_count(sc, wide) == setup_ranging(sc, np.array(x[0]), wide).pairs.shape[0]
    assert range_pair_count(sc, wide) > range_pair_count(sc)
    base = estimate_run(sc).memory_bytes
    assert estimate_run(sc, options=EngineOptions()).memory_bytes == base
    few = EngineOptions(ranges_store_max=10)  # (the whole run is one input block here)
    assert estimate_run(sc, options=few).memory_bytes < base  # fewer ranges stored


def test_the_time_estimate_counts_the_range_pairs(shapes: dict[str, Scenario]) -> None:
    # The model (benchmarks/bench_limits.py fits its constants and checks it within
    # 0.47-1.32 x of the measured time over 7 shapes): steps x robots, the set-up rank
    # check 4 m (2R)^2, and per ranging instant a fixed part plus one per pair.
    from coopdiag.simulation import limits

    est = {k: limits.estimate_run(sc) for k, sc in shapes.items()}
    for e in est.values():
        formula = (e.steps * e.robots * limits._S_PER_ROBOT_STEP
                   + 4.0 * e.range_pairs * (2 * e.robots) ** 2 * limits._S_PER_SETUP_FLOP
                   + e.ranging_instants * (limits._S_PER_FIX
                                           + e.range_pairs * limits._S_PER_PAIR_FIX
                                           + e.robots * limits._S_PER_ROBOT_FIX))
        assert e.run_seconds == pytest.approx(formula, rel=1e-12)
        assert e.seconds > e.run_seconds  # plus the observer design
    sparse, dense = est["sparse"], est["dense"]
    assert (sparse.steps, sparse.robots) == (dense.steps, dense.robots)
    assert dense.range_pairs > 1.5 * sparse.range_pairs
    # the same steps and robots: the dense team costs more by its extra pairs only
    extra = dense.range_pairs - sparse.range_pairs
    assert dense.run_seconds - sparse.run_seconds == pytest.approx(
        extra * (dense.ranging_instants * limits._S_PER_PAIR_FIX
                 + 4.0 * (2 * dense.robots) ** 2 * limits._S_PER_SETUP_FLOP), rel=1e-9)
    assert "range pairs" in dense.describe()


def test_a_fault_too_close_to_the_end_is_warned(paper: Scenario) -> None:
    sc = paper.with_overrides({"simulation.duration": 10.0, "faults.0.start": 9.97})
    (w,) = scenario_warnings(sc)
    assert w.startswith("faults.0.start") and "no alarm can rise" in w
    assert scenario_warnings(paper.with_overrides({"simulation.duration": 10.0,
                                                   "faults.0.start": 9.5})) == ()


def test_a_streamed_estimate_counts_one_chunk_not_the_run() -> None:
    from coopdiag.simulation import team_scenario

    # (both longer than one chunk, both with the stored ranges at their bound)
    short, long = team_scenario(1000, duration=100.0), team_scenario(1000, duration=1000.0)
    mem = {(sc.simulation.duration, s): estimate_run(sc, stream=s).memory_bytes
           for sc in (short, long) for s in (False, True)}
    assert mem[(100.0, True)] < mem[(100.0, False)]
    # in memory the stored samples grow 10x; streamed only the fixes' status (K x R int64)
    # and the fix log grow
    grown = mem[(1000.0, True)] - mem[(100.0, True)]
    assert grown < 0.1 * (mem[(1000.0, False)] - mem[(100.0, False)])
    K = 10_001 - 1001
    assert grown == pytest.approx(K * (1000 * 8 + 200), rel=1e-6)
