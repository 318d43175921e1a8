"""The run workflows as library calls: what they write is the run's, progress and warnings
go to the callbacks."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from coopdiag.errors import ArgumentError, IntegrityError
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


def _never_simulate(monkeypatch: pytest.MonkeyPatch) -> None:
    def never(*_a: object, **_k: object) -> SimulationResult:
        raise AssertionError("simulated before the arguments were checked")

    monkeypatch.setattr(workflows_run, "_simulate", never)


@pytest.mark.parametrize("case", ["out is a file", "out holds foreign files", "out under a file",
                                  "record exists", "record without a '' run",
                                  "record under a file"])
def test_run_and_write_checks_out_and_record_before_any_run(
        case: str, tiny: Scenario, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _never_simulate(monkeypatch)
    out, record = tmp_path / "o", tmp_path / "rec"
    runs: dict[str, Scenario] = {"": tiny}
    error: type[Exception] = ArgumentError
    if case == "out is a file":
        out.write_text("mine")
        match = "^out .*: exists and is not a directory"
    elif case == "out holds foreign files":
        out.mkdir()
        (out / "notes.txt").write_text("mine")
        error, match = IntegrityError, "holds files coopdiag did not write"
    elif case == "out under a file":
        (tmp_path / "f").write_text("mine")
        out = tmp_path / "f" / "o"
        match = "^out .*is a file, not a directory"
    elif case == "record exists":
        record.mkdir()
        (record / "x").write_text("mine")
        match = "^record .*: exists; a recording goes into a new folder"
    elif case == "record without a '' run":
        runs = {"a": tiny}
        match = r"^record: records the run labelled ''.*the labels \['a'\]"
    else:
        (tmp_path / "f").write_text("mine")
        record = tmp_path / "f" / "rec"
        match = "^record .*is a file, not a directory"
    before = sorted(p.name for p in tmp_path.rglob("*"))
    with pytest.raises(error, match=match):
        run_and_write(runs, 0, out, record=record if "record" in case else None)
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written


@pytest.mark.parametrize(("runs", "seed", "match"), [
    ({}, 0, r"^runs: expected at least one run"),
    ([Scenario.paper()], 0, r"^runs: expected a mapping of labels to Scenarios .* list"),
    ({"": "x.toml"}, 0, r"^runs\[''\]: expected a coopdiag Scenario .*load_scenario\('x.toml'\)"),
    ({"": Scenario.paper()}, True, r"^seed: expected an integer in 0..2\^64-1, received True"),
])
def test_run_and_write_refuses_wrong_arguments(runs: object, seed: object, match: str,
                                               tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    _never_simulate(monkeypatch)
    with pytest.raises(ArgumentError, match=match):
        run_and_write(runs, seed, tmp_path / "o")  # type: ignore[arg-type]
    assert not (tmp_path / "o").exists()


def test_run_streamed_checks_out_before_the_run(tiny: Scenario, tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    _never_simulate(monkeypatch)
    (tmp_path / "o").write_text("mine")
    with pytest.raises(ArgumentError, match=r"^out .*: exists and is not a directory"):
        run_streamed(tiny, 0, tmp_path / "o")
    with pytest.raises(ArgumentError, match=r"^scenario: expected a coopdiag Scenario"):
        run_streamed("x.toml", 0, tmp_path / "p")  # type: ignore[arg-type]


def test_title_and_version_default_to_the_out_name_and_the_package(
        tiny: Scenario, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import coopdiag
    import coopdiag.report.output as output

    real = simulate(tiny, seed=0)
    monkeypatch.setattr(workflows_run, "_simulate", lambda *_a, **_k: real)
    seen: dict[str, object] = {}

    def writer(out: Path, runs: dict[str, SimulationResult], **kw: object) -> output.OutputSet:
        seen.update(kw)
        return output.OutputSet(Path(out), ("manifest.json",), {}, ())

    monkeypatch.setattr(output, "write_outputs", writer)
    run_and_write({"": tiny}, 0, tmp_path / "myrun")
    assert seen["title"] == "coopdiag run: myrun" and seen["version"] == coopdiag.__version__
    run_and_write({"nominal": tiny, "faulty": tiny, "faulty_ftc": tiny}, 0, tmp_path / "d")
    assert seen["title"] == "coopdiag demo: d"
