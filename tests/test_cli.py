"""The command line: exit statuses 0/2/1, outputs of demo/run, analyze tables."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from html import escape
from pathlib import Path

import pytest

from coopdiag import cli
from coopdiag.io.results import read_results, result_groups
from coopdiag.simulation.scenario import Scenario
from coopdiag.workflows import run as workflows_run

SHORT = {"simulation.duration": 45.0}  # the paper's fault starts at 40 s

DEMO_FIGURES = {
    "distances.png", "trajectories.png", "localization_error.png", "tracking_nominal.png",
    "tracking_faulty.png", "tracking_ftc.png", "tracking_error.png", "residuals.png",
    "fault_estimates_nominal.png", "fault_estimates_faulty.png",
}


def _files(d: Path) -> set[str]:
    return {p.name for p in d.iterdir()} if d.exists() else set()


@pytest.fixture
def short_paper(monkeypatch: pytest.MonkeyPatch) -> Scenario:
    short = Scenario.paper().with_overrides(SHORT)
    monkeypatch.setattr(Scenario, "paper", classmethod(lambda cls: short))
    return short


@pytest.fixture
def short_toml(tmp_path: Path) -> Path:
    text = (Path(__file__).parents[1] / "scenarios" / "paper.toml").read_text()
    text = re.sub(r"(?m)^duration = .*$", "duration = 45.0", text)
    p = tmp_path / "short.toml"
    p.write_text(text)
    return p


# ------------------------------------------------------------------ exit status 2


def test_bad_toml_exit_2_and_nothing_written(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[simulation\nduration = 1\n")
    out = tmp_path / "out"
    assert cli.main(["run", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "not valid TOML" in err and err.count("\n") == 1
    assert not out.exists()
    assert _files(tmp_path) == {"bad.toml"}


def test_invalid_scenario_lists_each_problem(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[simulation]\ndt = -1\ncolour = 3\n\n[[robots]]\nmodel = 'tank'\n")
    assert cli.main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "simulation.dt" in err and "colour" in err and "robots.0.model" in err
    assert _files(tmp_path) == {"bad.toml"}


def test_missing_file_usage_errors_and_analyze_arguments(tmp_path: Path, capsys) -> None:
    assert cli.main(["run", str(tmp_path / "nope.toml")]) == 2
    assert "no such scenario file" in capsys.readouterr().err
    assert cli.main(["analyze"]) == 2
    assert "exactly one" in capsys.readouterr().err
    assert cli.main(["analyze", str(tmp_path / "nope.toml")]) == 2
    assert cli.main(["frobnicate"]) == 2
    assert cli.main(["run", "x.toml", "--seed", "abc"]) == 2
    assert cli.main(["campaign"]) == 2  # not a command (yet): no fake one
    f = tmp_path / "file"
    f.write_text("x")
    assert cli.main(["demo", "--out", str(f)]) == 2
    assert "not a directory" in capsys.readouterr().err
    assert cli.main(["--help"]) == 0
    assert "demo" in capsys.readouterr().out


def test_unwritable_output_directory_is_bad_input(monkeypatch, tmp_path: Path, capsys):
    import os

    monkeypatch.setattr(os, "access", lambda path, mode: False)
    assert cli.main(["demo", "--out", str(tmp_path / "o")]) == 2
    assert "no permission to write" in capsys.readouterr().err
    assert _files(tmp_path) == set()


def test_coopdiag_value_error_is_bad_input(monkeypatch, tmp_path: Path, capsys) -> None:
    from coopdiag.errors import DimensionError

    def boom(*a, **k):
        raise DimensionError("dt: the discretized observer is unstable at dt = 0.5")

    monkeypatch.setattr(workflows_run, "_simulate", boom)
    assert cli.main(["demo", "--out", str(tmp_path / "o")]) == 2
    assert "discretized observer is unstable" in capsys.readouterr().err
    assert _files(tmp_path) == set()


# ------------------------------------------------------------------ exit status 1


def test_internal_failure_exit_1(monkeypatch, tmp_path: Path, capsys) -> None:
    def boom(*a, **k):
        raise RuntimeError("something broke inside")

    monkeypatch.setattr(workflows_run, "_simulate", boom)
    assert cli.main(["demo", "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "internal error: RuntimeError: something broke inside" in err
    assert "Traceback" in err
    assert _files(tmp_path) == set()


# ------------------------------------------------------------------ analyze


def test_analyze_paper_tables(capsys) -> None:
    assert cli.main(["analyze", "--paper"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"paper: the paper's outputs.*4 of 6", out)
    assert re.search(r"augmented: .*6 of 6", out)
    assert re.search(r"full \(this scenario\).*6 of 6", out)
    assert "[phi, xQ_dot, yQ_dot, phi_dot]" in out and "rank 4 of 4" in out
    assert "[xQ, yQ]" in out
    assert "range Jacobian rank" in out and "6 of 6" in out
    assert "paper's rule (Algorithm 1 as printed)" in out
    assert "invariant zero" in out  # the paper's outputs: no UIO, with the reason
    assert re.search(r"UIO \+ FAFE exist\s*│\s*no\s*│\s*no\s*│\s*yes", out)
    assert "LMI solve time" in out


def test_analyze_scenario_file(short_toml: Path, tmp_path: Path, capsys) -> None:
    assert cli.main(["analyze", str(short_toml)]) == 0
    assert "4 of 6" in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text("[[robots]]\nmodel = 'omni3'\nwheels = 4\n")
    assert cli.main(["analyze", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "robots.0.wheels: unknown key" in err


# ------------------------------------------------------------------ demo and run


def test_demo_writes_the_output_set(short_paper, tmp_path: Path, capsys) -> None:
    out = tmp_path / "demo"
    assert cli.main(["demo", "--out", str(out)]) == 0
    files = _files(out)
    assert {"results.nc", "metrics.json", "report.html", "manifest.json"} | DEMO_FIGURES == files
    m = json.loads((out / "metrics.json").read_text(),
                   parse_constant=lambda c: pytest.fail(f"non-JSON token {c}"))
    assert {"nominal", "faulty", "faulty_ftc", "per_robot"} <= set(m)
    assert m["false_alarms"] == m["nominal"]["false_alarms"]
    assert m["fault_detection_delay_s"] == m["faulty"]["fault_detection_delay_s"]
    assert m["tracking_error_max_m"] == m["faulty_ftc"]["tracking_error_max_m"]
    assert m["position_estimate_max_error_m"] == m["nominal"]["position_estimate_max_error_m"]
    for k, v in m.items():
        if k not in ("per_robot", "nominal", "faulty", "faulty_ftc", "faults", "warnings"):
            assert v is None or isinstance(v, (bool, int, float)), k
    assert m["faults"] == m["faulty"]["faults"] and m["faults"][0]["isolated_actuators"] == [0]
    # every warning of the report: in metrics.json (each run's, prefixed) and on stderr
    assert m["warnings"] == [f"{run}: {w}" for run in ("nominal", "faulty", "faulty_ftc")
                             for w in m[run]["warnings"]]
    assert any("phi_dot" in w for w in m["faulty"]["warnings"])  # the fault spins robot 0 up
    captured = capsys.readouterr()
    assert captured.err.splitlines() == [f"coopdiag: warning: {w}" for w in m["warnings"]]
    assert result_groups(out / "results.nc") == ["faulty_ftc", "nominal"]
    ds = read_results(out / "results.nc")
    assert ds.attrs["run"] == "faulty" and ds.sizes["robot"] == 3
    assert float(ds["injected_fault"].values[-1, 0, 0]) == 5.0
    nominal = read_results(out / "results.nc", group="nominal")
    assert float(abs(nominal["injected_fault"]).max()) == 0.0
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(DEMO_FIGURES)
    assert "http://" not in html and "https://" not in html
    assert all(escape(w) in html for w in m["warnings"])
    assert "Targets" in captured.out
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left


def test_run_writes_one_run_and_is_atomic_on_failure(short_toml: Path, tmp_path: Path,
                                                     monkeypatch) -> None:
    out = tmp_path / "run"
    bag = tmp_path / "bag"
    assert cli.main(["run", str(short_toml), "--seed", "3", "--out", str(out),
                     "--record", str(bag)]) == 0
    from coopdiag.io.logs import read_log

    log = read_log(bag)  # the recording and its team.toml
    assert log.robots == ("r0", "r1", "r2") and log.streams[0].commands.kind == "effort"
    assert log.streams[0].odometry.t[-1] == pytest.approx(45.0)
    assert cli.main(["run", str(short_toml), "--record", str(bag)]) == 2  # exists
    assert {"results.nc", "metrics.json", "report.html", "tracking.png", "residuals.png",
            "fault_estimates.png"} <= _files(out)
    ds = read_results(out / "results.nc")
    assert ds.attrs["seed"] == 3
    assert result_groups(out / "results.nc") == []
    m = json.loads((out / "metrics.json").read_text())
    assert "nominal" not in m and len(m["per_robot"]["tracking_error_max_m"]) == 3
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}

    # a failure after some files were staged leaves the previous output set untouched
    import coopdiag.report.output as output

    calls = {"n": 0}
    real = output.render_png

    def flaky(spec, **kw):
        calls["n"] += 1
        if calls["n"] == 3:
            raise RuntimeError("renderer crashed (injected)")
        return real(spec, **kw)

    monkeypatch.setattr(output, "render_png", flaky)
    assert cli.main(["run", str(short_toml), "--out", str(out)]) == 1
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    new = tmp_path / "fresh" / "run"
    calls["n"] = 0
    assert cli.main(["run", str(short_toml), "--out", str(new)]) == 1
    assert not (tmp_path / "fresh").exists()


def test_python_dash_m_entry_point(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("nonsense = [\n")
    proc = subprocess.run([sys.executable, "-m", "coopdiag", "run", str(bad)],
                          capture_output=True, text=True, cwd=tmp_path, check=False)
    assert proc.returncode == 2, proc.stderr
    assert "not valid TOML" in proc.stderr
    assert _files(tmp_path) == {"bad.toml"}


def test_import_coopdiag_keeps_plotting_and_cli_out() -> None:
    code = ("import sys, coopdiag; "
            "bad = [m for m in ('matplotlib', 'typer', 'rich', 'coopdiag.report', "
            "'coopdiag.cli') if m in sys.modules]; print(bad)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert proc.stdout.strip() == "[]"
    import coopdiag

    assert callable(coopdiag.write_results) and callable(coopdiag.read_results)
