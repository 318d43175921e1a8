"""The run workflows as library calls: what they write is the run's, progress and warnings
go to the callbacks."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from coopdiag.io.metrics import validate_metrics
from coopdiag.report.output import STREAM_OUTPUT_FILES
from coopdiag.simulation import simulate, team_scenario
from coopdiag.simulation.result import SimulationResult
from coopdiag.simulation.scenario import Scenario
from coopdiag.workflows import run as workflows_run
from coopdiag.workflows import run_and_write, run_streamed


@pytest.fixture(scope="module")
def tiny() -> Scenario:
    return team_scenario(3, duration=1.0)


def test_run_streamed_writes_the_run_it_returns(tiny: Scenario, tmp_path: Path) -> None:
    out = tmp_path / "s"
    steps: list[tuple[str, float]] = []
    done = run_streamed(tiny, 4, out, version="9.9", command=("coopdiag", "run", "x"),
                        progress=lambda d, f: steps.append((d, f)))
    ref = simulate(tiny, seed=4)
    assert done.directory == out
    assert done.files == tuple(sorted(p.name for p in out.iterdir()))
    assert set(done.files) == {*STREAM_OUTPUT_FILES, "manifest.json"}
    assert done.size_bytes == sum(p.stat().st_size for p in out.iterdir())
    np.testing.assert_array_equal(np.load(out / "state.npy")[: ref.time.size], ref.state)
    assert json.loads((out / "metrics.json").read_text()) == json.loads(
        json.dumps(validate_metrics(ref.metrics())))
    assert done.metrics["localization_rmse_m"] == ref.metrics()["localization_rmse_m"]
    assert done.divergences == ()
    assert done.warnings == tuple(f"run: {w}" for w in done.metrics.get("warnings") or [])
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["command"] == ["coopdiag", "run", "x"]
    fractions = [f for _, f in steps]
    assert fractions == sorted(fractions) and fractions[-1] == 0.95
    assert steps[0] == ("simulating (streamed to disk)", 0.0)


def test_run_and_write_warns_then_writes_what_it_ran(
        tiny: Scenario, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    note = "diverged at t = 0.5 s (robot 1): the plant or an observer became non-finite"
    real = simulate(tiny, seed=0)
    order: list[str] = []

    def diverging(sc: Scenario, seed: int, progress: object, stream: object = None
                  ) -> SimulationResult:
        assert seed == 7 and progress is not None
        return dataclasses.replace(real, notes=(*real.notes, note))

    import coopdiag.report.output as output

    def writer(out: Path, runs: dict[str, SimulationResult], **kw: object) -> output.OutputSet:
        order.append("write")
        assert list(runs) == [""] and runs[""].notes[-1] == note
        assert kw["title"] == "t" and kw["command"] == ["coopdiag", "run", "x"]
        metrics = {"warnings": ["w1"]}
        return output.OutputSet(Path(out), ("metrics.json", "manifest.json"), metrics, ())

    monkeypatch.setattr(workflows_run, "_simulate", diverging)
    monkeypatch.setattr(output, "write_outputs", writer)
    steps: list[float] = []

    def warn(lines: Sequence[str]) -> None:
        order.append(f"warn {list(lines)}")

    done = run_and_write({"": tiny}, 7, tmp_path / "o", title="t", version="0",
                         command=("coopdiag", "run", "x"), warn=warn,
                         progress=lambda _d, f: steps.append(f))
    assert order == [f"warn {[f'run: {note}']}", "write"]  # told before the set is written
    assert done.files == ("metrics.json", "manifest.json") and done.warnings == ("run: w1",)
    assert done.results[""].notes[-1] == note and done.record is None
    assert steps == sorted(steps) and steps[-1] == 1.0
