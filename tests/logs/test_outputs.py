"""The output set of a diagnosed log and the ``coopdiag diagnose`` command."""

from __future__ import annotations

import json
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from coopdiag import cli
from coopdiag.io.results import read_results
from coopdiag.report.log_output import LOG_OUTPUT_FILES, write_log_outputs


def test_output_set(faulty: tuple[Any, ...], tmp_path: Path) -> None:
    log, _, fusion, d = faulty
    out = tmp_path / "out"
    written = write_log_outputs(out, d, title="t", version="0", team_toml="# team\n",
                                beacons=log.beacons, dpi=40)
    names = set(written.files)
    assert set(LOG_OUTPUT_FILES) <= names
    assert {"trajectories.png", "position_error.png", "residuals.png",
            "fault_estimates_alpha.png", "fault_estimates_beta.png"} <= names
    assert "fault_estimates_gamma.png" not in names  # not diagnosed
    assert sorted(p.name for p in out.iterdir()) == sorted(names)
    ds = read_results(out / "results.nc")
    assert ds["position_estimate"].dims == ("time", "robot", "axis")
    assert list(ds["axis"].values) == ["x", "y"]
    assert list(ds["robot"].values) == ["alpha", "beta", "gamma"]
    np.testing.assert_array_equal(ds["time"].values, fusion.time)  # the log's clock
    np.testing.assert_array_equal(ds["position_estimate"].values, fusion.pose[:, :, :2])
    np.testing.assert_array_equal(ds["position_estimate_causal"].values,
                                  fusion.pose_causal[:, :, :2])
    np.testing.assert_array_equal(ds["alarm"].values, d.alarm)
    assert ds["alarm"].dtype == bool
    np.testing.assert_array_equal(ds["fault_estimate"].values, d.fault_estimate)
    np.testing.assert_array_equal(ds["heading"].values, fusion.pose[:, :, 2])
    assert list(ds["diagnosed"].values) == [True, True, False]
    assert ds.attrs["team_toml"] == "# team\n"
    m = json.loads((out / "metrics.json").read_text())
    assert m["per_robot"]["isolated_actuator"] == [None, 0, None]
    assert m["position_estimate_max_error_m"] is not None
    page = (out / "report.html").read_text()
    assert "no command stream" in page and "Team file" in page and "seed" not in page
    assert "alpha: yaw rate from the gyro" in page


def _log_dir(tmp_path: Path, synth: ModuleType, monkeypatch: pytest.MonkeyPatch,
             **kw: Any) -> Path:
    """A log directory with team.toml; the log is served by patching the CLI's reader
    and estimator hooks (swap for a written bag/tables once the readers exist)."""
    log, team, fusion = synth.synthetic_log(**kw)
    d = tmp_path / "log"
    d.mkdir()
    (d / "team.toml").write_text("# synthetic team\n")
    monkeypatch.setattr(cli, "_load_team", lambda path: team)
    monkeypatch.setattr(cli, "_read_log", lambda path, tm: log)
    monkeypatch.setattr(cli, "_fuse", lambda lg, tm: fusion)
    return d


def test_cli_diagnose(tmp_path: Path, synth: ModuleType, monkeypatch: pytest.MonkeyPatch,
                      capsys: pytest.CaptureFixture[str]) -> None:
    d = _log_dir(tmp_path, synth, monkeypatch, duration=12.0, fault_at=None)
    out = tmp_path / "out"
    assert cli.main(["diagnose", str(d), "--out", str(out)]) == 0
    assert set(LOG_OUTPUT_FILES) <= {p.name for p in out.iterdir()}
    text = capsys.readouterr().out
    assert "beta" in text and "no command stream" in text
    assert "wrote" in text and "diagnostics.mcap" in text


@pytest.mark.parametrize("case", ["no_team", "missing_config", "missing_log", "bad_input"])
def test_cli_diagnose_bad_input(tmp_path: Path, synth: ModuleType,
                                monkeypatch: pytest.MonkeyPatch,
                                capsys: pytest.CaptureFixture[str], case: str) -> None:
    d = _log_dir(tmp_path, synth, monkeypatch, duration=12.0, fault_at=None)
    out = tmp_path / "out"
    args = ["diagnose", str(d), "--out", str(out)]
    if case == "no_team":
        (d / "team.toml").unlink()
        want = "--config"
    elif case == "missing_config":
        args += ["--config", str(tmp_path / "nope.toml")]
        want = "no such team file"
    elif case == "missing_log":
        args[1] = str(tmp_path / "absent")
        want = "no such log"
    else:  # the nominal stretch starts after the log ends
        team = synth.team_config(startup=20.0)
        monkeypatch.setattr(cli, "_load_team", lambda path: team)
        want = "fault-free stretch"
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert want in err and len(err.strip().splitlines()) == 1
    assert not out.exists()  # nothing half-written
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
