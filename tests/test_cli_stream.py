"""``coopdiag run --stream``: the series streamed to disk, the limits with and without it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from coopdiag import cli
from coopdiag.io.scenario_file import scenario_to_toml
from coopdiag.report.output import STREAM_OUTPUT_FILES
from coopdiag.simulation import team_scenario
from coopdiag.simulation.engine import simulate
from coopdiag.workflows import run as workflows_run


@pytest.fixture(scope="module")
def big(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("big") / "team10k.toml"  # 10 000 robots x 100 s
    p.write_text(scenario_to_toml(team_scenario(10_000)))
    return p


def test_run_stream_writes_the_series_and_the_metrics(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    sc = team_scenario(4, duration=2.0)
    p = tmp_path / "t.toml"
    p.write_text(scenario_to_toml(sc))
    out = tmp_path / "o"
    assert cli.main(["run", str(p), "--out", str(out), "--stream"]) == 0
    assert sorted(q.name for q in out.iterdir()) == sorted((*STREAM_OUTPUT_FILES,
                                                            "manifest.json"))
    ref = simulate(sc)
    np.testing.assert_array_equal(np.load(out / "state.npy")[: ref.time.size], ref.state)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["localization_rmse_m"] == ref.metrics()["localization_rmse_m"]
    manifest = json.loads((out / "manifest.json").read_text())
    assert "state.npy" in json.dumps(manifest)
    # a second streamed run replaces the set (it is one of ours)
    assert cli.main(["run", str(p), "--out", str(out), "--stream", "--seed", "3"]) == 0
    assert cli.main(["run", str(p), "--out", str(tmp_path / "o2"), "--stream",
                     "--record", str(tmp_path / "rec")]) == 2
    assert not (tmp_path / "o2").exists() and not (tmp_path / "rec").exists()
    assert "not with --stream" in capsys.readouterr().err


def _reached(monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    seen: dict[str, Any] = {}

    def fake(sc: Any, seed: int, progress: Any, stream: Any = None) -> None:
        seen["stream"] = stream
        seen["staging"] = stream.open()
        raise KeyboardInterrupt  # Ctrl-C during the run

    monkeypatch.setattr(workflows_run, "_simulate", fake)
    return seen


def test_a_10000_robot_run_fits_only_when_streamed(big: Path, tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    seen = _reached(monkeypatch)
    out = tmp_path / "o"
    # in memory: refused (exit 2) with the estimate, and told that --stream would fit
    assert cli.main(["run", str(big), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "x 10,000 robots" in err and "the limit is 8 GB" in err
    assert "or pass --stream (the series go to disk in chunks: about " in err
    # streamed: the limit check lets it through to the simulation, with a stream target
    assert cli.main(["run", str(big), "--out", str(out), "--stream"]) == 130
    assert seen["staging"].is_dir() is False  # the staging folder was removed
    assert not out.exists()  # the interrupted run left nothing under the final name
    assert [q.name for q in tmp_path.iterdir()] == []
    # streamed but above the limit: refused with the streamed estimate
    assert cli.main(["run", str(big), "--out", str(tmp_path / "o"), "--stream",
                     "--max-memory", "500MB"]) == 2
    err = capsys.readouterr().err
    assert "x 10,000 robots" in err and ", streamed); the limit is 500 MB" in err
    assert "--stream (" not in err
