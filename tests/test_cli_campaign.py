"""`coopdiag campaign`: a real LocalCluster with two workers, resumable, summary and table."""

import json
from pathlib import Path

import pandas as pd
import pytest

import coopdiag as cd
from coopdiag.cli import main
from coopdiag.io.scenario_file import scenario_to_toml


@pytest.fixture(scope="module")
def short_scenario(tmp_path_factory: pytest.TempPathFactory) -> Path:
    sc = cd.Scenario.paper().with_overrides({"simulation.duration": 12.0})
    path = tmp_path_factory.mktemp("campaign") / "short.toml"
    path.write_text(scenario_to_toml(sc))
    return path


def test_campaign_runs_resumes_and_summarizes(short_scenario: Path, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "camp"
    args = ["campaign", str(short_scenario), "--runs", "4", "--out", str(out),
            "--workers", "2", "--min-magnitude", "0.05", "--max-magnitude", "5"]
    assert main(args) == 0
    table = pd.read_parquet(out / "runs.parquet")
    assert list(table["run_id"]) == [0, 1, 2, 3]
    assert table["error"].isna().all()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["summary"]["n_runs"] == 4
    assert (out / "roc.png").stat().st_size > 0

    # An interrupted campaign: one run file lost. The restart runs only that one.
    lost = out / "runs" / "run_000002.json"
    lost.unlink()
    kept = {p.name: p.stat().st_mtime_ns for p in (out / "runs").iterdir()}
    capsys.readouterr()
    assert main(args) == 0
    assert "3 already done, 1 to run" in capsys.readouterr().out
    assert lost.exists()
    assert {p.name: p.stat().st_mtime_ns for p in (out / "runs").iterdir()
            if p.name in kept} == kept

    # Nothing missing: no cluster (an unreachable scheduler would fail), nothing rerun.
    assert main([*args, "--scheduler", "tcp://127.0.0.1:1"]) == 0
    assert "4 already done, 0 to run" in capsys.readouterr().out

    # Another campaign in the same folder is refused, nothing mixed.
    assert main([*args[:-4], "--seed", "1"]) == 2


@pytest.mark.parametrize("bad", [["--runs", "0"], ["--runs", "2", "--seed", "-1"],
                                 ["--runs", "2", "--fault-free-share", "2"]])
def test_campaign_bad_input(short_scenario: Path, tmp_path: Path, bad: list[str]) -> None:
    out = tmp_path / "bad"
    assert main(["campaign", str(short_scenario), "--out", str(out), *bad]) == 2
    assert not (out / "runs.parquet").exists()


@pytest.mark.parametrize("bad, flag", [
    (["--fault-free-share", "2"], "--fault-free-share"),
    (["--min-magnitude", "9", "--max-magnitude", "3"], "--min-magnitude / --max-magnitude"),
    (["--max-runs", "-5"], "--max-runs: expected an integer >= 1, received -5"),
    (["--workers", "0"], "--workers: expected an integer >= 1, received 0"),
    (["--runs", "3", "--max-runs", "2"], "--runs: 3 is more than the limit of 2 runs "
     "(--max-runs); raise --max-runs to allow it"),
])
def test_campaign_errors_name_the_flags(short_scenario: Path, tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str], bad: list[str],
                                        flag: str) -> None:
    out = tmp_path / "bad"
    assert main(["campaign", str(short_scenario), "--out", str(out), "--runs", "2",
                 *bad]) == 2
    err = capsys.readouterr().err
    assert flag in err and "FaultSampling" not in err and "CampaignOptions" not in err


def test_fault_kinds_help_lists_the_registry(capsys: pytest.CaptureFixture[str]) -> None:
    from coopdiag.diagnosis.fault_kinds import (
        FaultKind,
        register_fault_kind,
        unregister_fault_kind,
    )

    register_fault_kind(FaultKind("toy-step", lambda tau, w: tau >= 0, "a toy kind"))
    try:  # registered after the command line was imported: the help still names it
        assert main(["campaign", "--help"]) == 0
    finally:
        unregister_fault_kind("toy-step")
    help_text = " ".join(capsys.readouterr().out.split())
    assert '"abrupt", "ramp", "intermittent" or "toy-step"' in help_text
