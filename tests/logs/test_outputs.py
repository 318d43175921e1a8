"""The output set of a diagnosed log and the ``coopdiag diagnose`` command."""

from __future__ import annotations

import json
from pathlib import Path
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


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real recording (``run --record``'s writer) of a short nominal paper run: the CLI
    reads, fuses and diagnoses it through the files."""
    from coopdiag.io.logs.bag_writer import write_recording
    from coopdiag.simulation import Scenario, simulate

    sc = Scenario.paper().with_overrides({"simulation.duration": 11.0, "faults": [],
                                          "diagnosis.startup": 2.0})
    return write_recording(tmp_path_factory.mktemp("rec") / "bag", simulate(sc, seed=1))


def test_cli_diagnose(tmp_path: Path, bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert cli.main(["diagnose", str(bag), "--out", str(out)]) == 0
    assert set(LOG_OUTPUT_FILES) <= {p.name for p in out.iterdir()}
    text = capsys.readouterr().out
    assert "r0" in text and "r2" in text
    assert "wrote" in text and "diagnostics.mcap" in text
    m = json.loads((out / "metrics.json").read_text())
    assert m["diagnosed_robots"] == 3 and m["alarmed_robots"] == 0 and m["findings"] == []
    assert m["position_estimate_max_error_m"] < 0.1  # fused through the real reader
    ds = read_results(out / "results.nc")
    assert list(ds["robot"].values) == ["r0", "r1", "r2"]


def _team(bag: Path, tmp_path: Path, edit: Any) -> Path:
    """The bag's team file changed by ``edit(text) -> text``, written beside the test."""
    p = tmp_path / "team.toml"
    p.write_text(edit((bag / "team.toml").read_text()))
    return p


@pytest.mark.parametrize("case", ["no_team", "missing_config", "missing_log", "corrupt",
                                  "unknown_topic", "beacon_missing", "never_heard",
                                  "fault_free_stretch"])
def test_cli_diagnose_bad_input(tmp_path: Path, bag: Path,
                                capsys: pytest.CaptureFixture[str], case: str) -> None:
    import shutil

    out = tmp_path / "out"
    args = ["diagnose", str(bag), "--out", str(out)]
    if case == "no_team":
        log = tmp_path / "bare"
        shutil.copytree(bag, log)
        (log / "team.toml").unlink()
        args[1] = str(log)
        want = "--config"
    elif case == "missing_config":
        args += ["--config", str(tmp_path / "nope.toml")]
        want = "no such team file"
    elif case == "missing_log":
        args[1] = str(tmp_path / "absent")
        want = "no such log"
    elif case == "corrupt":  # a bag cut in the middle of a chunk
        log = tmp_path / "cut"
        shutil.copytree(bag, log)
        mcap = next(log.glob("*.mcap"))
        data = mcap.read_bytes()
        mcap.write_bytes(data[: len(data) // 2])
        args[1] = str(log)
        want = "corrupt or truncated"
    elif case == "unknown_topic":
        args += ["--config", str(_team(bag, tmp_path,
                                       lambda t: t.replace('"/r1/odom"', '"/r1/odometry"')))]
        want = "/r1/odometry"
    elif case == "beacon_missing":  # two beacons left: the team cannot be localized
        def drop(t: str) -> str:
            i = t.index("[[beacons]]\nid = 103")
            return t[:i] + t[t.index("[ranging]"):]
        args += ["--config", str(_team(bag, tmp_path, drop))]
        want = "at least 3 beacons"
    elif case == "never_heard":  # a team of one robot the log never mentions
        def ghost(t: str) -> str:
            return ('[[robots]]\nname = "ghost"\nmodel = "omni3"\nid = 9\n\n'
                    + t[t.index("[[beacons]]"):])
        args += ["--config", str(_team(bag, tmp_path, ghost))]
        want = "no robot of the team file is heard"
    else:  # the nominal stretch starts after the log ends
        args += ["--config", str(_team(bag, tmp_path, lambda t: t.replace(
            "threshold = 0.3", 'threshold = "nominal"').replace("startup = 2.0",
                                                                "startup = 20.0")))]
        want = "fault-free stretch"
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if line.startswith("coopdiag: error")]
    assert len(errors) == 1 and want.lower() in errors[0].lower(), err  # one named error
    assert not out.exists()  # nothing half-written
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_diagnose_recording_is_the_pipeline_on_the_files(tmp_path: Path, bag: Path) -> None:
    # the library call of `coopdiag diagnose`: what it returns is what it wrote
    from coopdiag.io.metrics import validate_metrics
    from coopdiag.workflows import diagnose_recording

    out = tmp_path / "d"
    done = diagnose_recording(bag, bag / "team.toml", out, version="0",
                              command=("coopdiag", "diagnose", "x"))
    assert done.diagnosis.robots == ("r0", "r1", "r2") and done.directory == out
    assert json.loads((out / "metrics.json").read_text()) == json.loads(
        json.dumps(validate_metrics(done.diagnosis.metrics())))
    np.testing.assert_array_equal(read_results(out / "results.nc")["residual"].values,
                                  done.diagnosis.residual)
    assert set(done.files) == {p.name for p in out.iterdir()}
    assert set(LOG_OUTPUT_FILES) <= set(done.files) and done.seconds > 0
    assert json.loads((out / "manifest.json").read_text())["command"] == [
        "coopdiag", "diagnose", "x"]
    assert "coopdiag diagnose: bag" in (out / "report.html").read_text()
