"""The command line's guards: limits, exit statuses 2 and 130, the campaign lock and
quarantine, safe output names, --version. No Dask cluster is started here: the campaign
executor is replaced by an in-process stand-in where runs must happen."""

from __future__ import annotations

import contextlib
import json
import os
import re
import socket
from pathlib import Path
from typing import Any

import pytest

from coopdiag import cli
from coopdiag.io.lock import LOCK_NAME
from coopdiag.io.scenario_file import scenario_to_toml
from coopdiag.simulation import montecarlo
from coopdiag.simulation.scenario import Scenario
from coopdiag.workflows import run as workflows_run


@pytest.fixture(scope="module")
def short(tmp_path_factory: pytest.TempPathFactory) -> Path:
    sc = Scenario.paper().with_overrides({"simulation.duration": 12.0})
    p = tmp_path_factory.mktemp("hard") / "short.toml"
    p.write_text(scenario_to_toml(sc))
    return p


def _toml(tmp_path: Path, overrides: dict[str, Any], name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(scenario_to_toml(Scenario.paper().with_overrides(overrides)))
    return p


def _no_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*a: Any, **k: Any) -> None:
        pytest.fail("the command simulated although its input was refused")

    monkeypatch.setattr(workflows_run, "_simulate", boom)


def _fake_row(spec: montecarlo.RunSpec) -> dict[str, Any]:
    return {"faulty": spec.faulty, "fault_detected": spec.faulty,
            "isolated_actuator": spec.actuator,
            "false_alarms": 0, "fault_detection_delay_s": 0.2 if spec.faulty else None,
            "identified_magnitude": spec.magnitude, "fault_magnitude": spec.magnitude,
            "residual_peak_fault_free": 0.1 + 0.01 * spec.run_id,
            "residual_peak_fault": 2.0 if spec.faulty else None, "threshold": 1.0}


def _executor(stop_after: int | None = None):
    """An in-process run_campaign: rows from _fake_row; Ctrl-C after ``stop_after`` rows."""
    def run(fn, specs, *, done=(), on_row, progress=None, status=None, **kw):
        todo = [s for s in specs if s.run_id not in set(done)]
        if status is not None:
            status("starting 2 local worker processes")
        for k, s in enumerate(todo, start=1):
            if stop_after is not None and k > stop_after:
                raise KeyboardInterrupt
            on_row(montecarlo._safe_call(_fake_row, s))
            if progress is not None:
                progress(k, len(todo))
        return len(todo)
    return run


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    from coopdiag import __version__

    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"coopdiag {__version__}"


@pytest.mark.parametrize(("overrides", "options", "message"), [
    ({"simulation.duration": 1e6}, [], r"needs 2\d\d GB of memory .*100,000,000 steps x 3 "
     r"robots.*the limit is 8 GB: shorten the run or raise simulation.store_every \(the "
     r"stored samples .*: \d+ % of it\)(, or pass --stream \(the series go to disk in "
     r"chunks: about [0-9.]+ GB\))?, or pass --max-memory"),
    ({"observer.n_phi": 200_000}, [], r"the limit is 8 GB: lower observer.n_phi \(the "
     r"observer design's n_phi = 200,000: \d+ % of it\), or pass --max-memory"),
    ({"observer.n_phi": 200_000}, ["--max-memory", "1TB"], r"needs about [0-9.]+ days .*n_phi = "
     r"200,000.*the limit is 6 h: lower observer.n_phi \(the observer design's n_phi = "
     r"200,000: 100 % of it\), or pass --max-time"),
    ({"simulation.duration": 1e6}, ["--max-memory", "2kb"], "the limit is 2 kB"),
    ({}, ["--max-memory", "lots"], "--max-memory 'lots': expected a number with a unit"),
])
def test_run_refuses_before_allocating(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                       capsys: pytest.CaptureFixture[str],
                                       overrides: dict[str, Any], options: list[str],
                                       message: str) -> None:
    _no_simulation(monkeypatch)
    p = _toml(tmp_path, overrides)
    assert cli.main(["run", str(p), "--out", str(tmp_path / "o"), *options]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("coopdiag: error: ")
    assert __import__("re").search(message, err), err
    assert sorted(q.name for q in tmp_path.iterdir()) == ["s.toml"]


def test_a_large_team_is_refused_by_its_estimate(tmp_path: Path, monkeypatch,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    _no_simulation(monkeypatch)
    p = tmp_path / "team.toml"  # 10 000 robots on the default circle, default everything
    p.write_text("".join(f"[[beacons]]\nposition = {b}\n" for b in ("[0, 0]", "[9, 0]", "[0, 9]"))
                 + "[[robots]]\n" * 10_000)
    assert cli.main(["run", str(p), "--out", str(tmp_path / "o")]) == 2
    assert "x 10,000 robots" in capsys.readouterr().err


@pytest.mark.parametrize("args", [
    ["--runs", "1000000000"], ["--runs", "1e9"], ["--runs", "2", "--seed", str(2**64)],
    ["--runs", "2", "--scheduler", "http://localhost:8787"],
    ["--runs", "2", "--scheduler", "tcp://10.1.2.3:8786"],
    ["--runs", "2", "--connect-timeout", "0"], ["--runs", "2", "--workers", "0"],
])
def test_campaign_bad_input_is_refused_before_any_file(short: Path, tmp_path: Path,
                                                       args: list[str], capsys) -> None:
    out = tmp_path / "camp"
    assert cli.main(["campaign", str(short), "--out", str(out), *args]) == 2
    assert not out.exists()
    err = capsys.readouterr().err
    if "10.1.2.3" in args[-1]:
        assert "requires" not in err and "plain tcp://" in err and "--insecure" in err
        assert "pickles" in err


def test_seed_beyond_64_bits_and_safe_default_names(short: Path, monkeypatch,
                                                    capsys) -> None:
    _no_simulation(monkeypatch)
    assert cli.main(["run", str(short), "--seed", str(2**64)]) == 2
    assert "0..2^64-1" in capsys.readouterr().err
    for name, expected in (("...toml", "out/scenario"), ("../../x.toml", "out/x"),
                           (".hidden.toml", "out/hidden"), ("a b;c.toml", "out/a_b_c")):
        assert cli._default_out(Path(name)) == Path(expected)
        assert cli._default_out(Path(name), "-campaign").parent == Path("out")


def test_unwritable_out_is_refused_before_the_run(short: Path, tmp_path: Path, monkeypatch,
                                                   capsys) -> None:
    import coopdiag.io.atomic as atomic

    _no_simulation(monkeypatch)

    def read_only(*a: Any, **k: Any) -> Path:
        raise OSError(30, "Read-only file system")

    monkeypatch.setattr(atomic, "_create_temp_file", read_only)
    assert cli.main(["run", str(short), "--out", str(tmp_path / "o")]) == 2
    assert "cannot write in" in capsys.readouterr().err


def test_an_out_with_foreign_files_is_refused_before_the_run(short: Path, tmp_path: Path,
                                                             monkeypatch, capsys) -> None:
    _no_simulation(monkeypatch)
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "tracking.png").write_text("an older set's figure: replaceable")
    assert cli.main(["run", str(short), "--out", str(out)]) == 2
    assert "files coopdiag did not write (notes.txt)" in capsys.readouterr().err


def test_a_locked_campaign_folder_exits_2_naming_the_holder(short: Path, tmp_path: Path,
                                                            monkeypatch, capsys) -> None:
    monkeypatch.setattr(montecarlo, "run_campaign", _executor())
    out = tmp_path / "camp"
    out.mkdir()
    (out / LOCK_NAME).write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                             "since": "2026-12-16T01:02:03Z"}))
    assert cli.main(["campaign", str(short), "--runs", "2", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"in use by another campaign (pid {os.getpid()} on {socket.gethostname()}, " \
           "since 2026-12-16T01:02:03Z)" in err
    assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]  # nothing else touched


def test_ctrl_c_says_what_is_saved_and_exits_130(short: Path, tmp_path: Path, monkeypatch,
                                                 capsys) -> None:
    out = tmp_path / "camp"
    p = _toml(tmp_path, {"simulation.duration": 2.0, "simulation.store_every": 1000})
    args = ["campaign", str(p), "--runs", "4", "--out", str(out)]
    monkeypatch.setattr(montecarlo, "run_campaign", _executor(stop_after=2))
    assert cli.main(args) == 130
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("coopdiag: warning: simulation.store_every = 1000 exceeds the "
                             "200 steps of the run")  # printed before any run
    assert err[1:] == [f"coopdiag: interrupted; 2 of 4 runs saved in {out}; run the same "
                       "command to resume"]
    assert not (out / LOCK_NAME).exists() and not (out / "runs.parquet").exists()
    monkeypatch.setattr(montecarlo, "run_campaign", _executor())
    assert cli.main(args) == 0
    assert "2 already done, 2 to run" in capsys.readouterr().out


def test_damaged_files_are_quarantined_and_redone(short: Path, tmp_path: Path, monkeypatch,
                                                  capsys) -> None:
    import pandas as pd

    monkeypatch.setattr(montecarlo, "run_campaign", _executor())
    out = tmp_path / "camp"
    args = ["campaign", str(short), "--runs", "4", "--out", str(out)]
    assert cli.main(args) == 0
    first = capsys.readouterr().out
    assert "starting 2 local worker processes" in first and "ETA" in first
    (out / "runs" / "run_000002.json").write_text('{"run_id": 2, "fault_det')  # truncated
    (out / "campaign.json").write_text("")
    assert cli.main(args) == 0
    text = capsys.readouterr().out
    assert "quarantined 2 damaged file(s)" in text.replace("\n", "")
    assert "campaign.json: empty" in text and "run_000002.json: truncated" in text
    # campaign.json was lost: the other run files are kept because they name this campaign
    assert "4 runs, 3 already done, 1 to run" in text
    assert list(pd.read_parquet(out / "runs.parquet")["run_id"]) == [0, 1, 2, 3]
    assert len(list((out / "quarantine").glob("*.why.txt"))) == 2
    (out / "campaign.json").write_text("[]")
    assert cli.main(args) == 2
    assert "corrupted" in capsys.readouterr().err


def test_an_unreachable_scheduler_is_bad_input(short: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "camp"
    assert cli.main(["campaign", str(short), "--runs", "1", "--out", str(out),
                     "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "0.2"]) == 2
    err = capsys.readouterr().err
    assert "no Dask scheduler answered within 0.2 s" in err and err.count("\n") == 1
    assert not out.exists()  # nothing of this invocation is left


def test_a_diverging_run_says_where(tmp_path: Path, monkeypatch, capsys) -> None:
    from types import SimpleNamespace

    import coopdiag.report.output as output

    note = "diverged at t = 1.01 s (robot 0): the plant or an observer became non-finite"
    monkeypatch.setattr(workflows_run, "_simulate", lambda *a, **k: SimpleNamespace(notes=(note,)))

    def stop(*a: Any, **k: Any) -> None:
        raise RuntimeError("writer not needed here")

    monkeypatch.setattr(output, "write_outputs", stop)
    p = _toml(tmp_path, {"simulation.duration": 2.0})
    assert cli.main(["run", str(p), "--out", str(tmp_path / "o")]) == 1
    assert f"coopdiag: warning: run: {note}" in capsys.readouterr().err


def test_ctrl_c_during_a_run_leaves_nothing(short: Path, tmp_path: Path, monkeypatch,
                                            capsys) -> None:
    def interrupt(*a: Any, **k: Any) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(workflows_run, "_simulate", interrupt)
    assert cli.main(["run", str(short), "--out", str(tmp_path / "o")]) == 130
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("coopdiag: warning: faults.0.start = 40 s")  # 12 s run
    assert err[1:] == ["coopdiag: interrupted (an unfinished output set is discarded)"]
    assert not (tmp_path / "o").exists()


def test_a_slow_observer_is_refused_with_its_time_constant_and_a_slowish_one_warned(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from coopdiag.simulation import simulate

    # psi = 1e-5 /s: the slowest mode's time constant ~1e5 s > max_settle = 1000 s
    p = _toml(tmp_path, {"simulation.duration": 0.2, "observer.psi": 1e-5}, "slow.toml")
    assert cli.main(["run", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert re.search(r"time constant \S+e\+0[45] s.*max_settle = 1000 s; .*observer\.psi", err)
    assert not (tmp_path / "o").exists()
    # psi = 0.01 /s: accepted (settles in ~300 s < 1000 s) but longer than the 0.2 s run;
    # the CLI prints every note of the run as a warning (checked by hand: "coopdiag:
    # warning: run: observer: its slowest mode ... longer than the run")
    sc = Scenario.paper().with_overrides({"simulation.duration": 0.2, "observer.psi": 0.01})
    notes = simulate(sc, seed=0).notes
    assert any(re.search(r"time constant \S+ s and settles to 5 % in \S+ s, longer than the "
                         r"run \(0\.2 s\).*raise observer\.decay or observer\.psi", n)
               for n in notes), notes


@pytest.mark.parametrize("value", ["inf", "nan", "1e300", "0"])
def test_connect_timeout_must_be_finite_and_bounded(short: Path, tmp_path: Path, capsys,
                                                    value: str) -> None:
    out = tmp_path / "c"
    assert cli.main(["campaign", str(short), "--runs", "2", "--connect-timeout", value,
                     "--out", str(out)]) == 2
    assert "--connect-timeout" in capsys.readouterr().err
    assert not out.exists()


def test_deep_table_headers_and_a_bom_are_clear(tmp_path: Path, short: Path, capsys) -> None:
    deep = tmp_path / "d.toml"
    deep.write_text("[" + ".".join(["a"] * 1000) + "]\nb=1\n")
    assert cli.main(["analyze", str(deep)]) == 2
    assert "nested too deeply" in capsys.readouterr().err
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + short.read_bytes())
    assert cli.main(["analyze", str(bom)]) == 0


def test_a_lock_path_that_is_a_folder_is_bad_input(short: Path, tmp_path: Path, monkeypatch,
                                                   capsys) -> None:
    monkeypatch.setattr(montecarlo, "run_campaign", _executor())
    out = tmp_path / "c"
    (out / LOCK_NAME).mkdir(parents=True)
    assert cli.main(["campaign", str(short), "--runs", "2", "--out", str(out)]) == 2
    assert "not a lock file" in capsys.readouterr().err


@pytest.mark.parametrize("damage", [
    {"run_id": 1},  # valid JSON, not a row
    {"run_id": 1, "error": None, "faulty": "yes"},  # missing keys, wrong type
])
def test_valid_json_that_is_not_a_row_is_quarantined(short: Path, tmp_path: Path, monkeypatch,
                                                     capsys, damage: dict[str, Any]) -> None:
    import pandas as pd

    monkeypatch.setattr(montecarlo, "run_campaign", _executor())
    out = tmp_path / "camp"
    args = ["campaign", str(short), "--runs", "3", "--out", str(out)]
    assert cli.main(args) == 0
    capsys.readouterr()
    row = json.loads((out / "runs" / "run_000001.json").read_text())
    (out / "runs" / "run_000001.json").write_text(json.dumps({**damage,
                                                              "campaign": row["campaign"]}))
    assert cli.main(args) == 0
    text = capsys.readouterr().out.replace("\n", " ")
    assert "run_000001.json: not a valid row" in text and "1 to run" in text
    assert list(pd.read_parquet(out / "runs.parquet")["run_id"]) == [0, 1, 2]
    assert cli.main(args) == 0  # and the next resume is clean


def test_row_problem_names_the_key() -> None:
    from coopdiag.diagnosis.campaign_stats import ROW_SCHEMA, row_problem

    good = {"run_id": 0, "error": None, **dict.fromkeys(ROW_SCHEMA, None), "faulty": False}
    assert row_problem(good) is None
    assert row_problem({"run_id": 0, "error": "ValueError: x"}) is None
    assert "missing keys ['error']" in str(row_problem({"run_id": 2}))
    assert "false_alarms True" in str(row_problem({**good, "false_alarms": True}))
    assert "run_id" in str(row_problem({**good, "run_id": "2"}))


def test_tiny_dt_and_no_beacons_give_short_clear_messages(tmp_path: Path, short: Path,
                                                          capsys) -> None:
    text = short.read_text()
    tiny = tmp_path / "dt.toml"
    tiny.write_text(text.replace("dt = 0.01", "dt = 1e-300", 1))
    assert "dt = 1e-300" in tiny.read_text()
    assert cli.main(["run", str(tiny), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert len(err) < 400 and "e+" in err
    sc = Scenario.from_toml(short)
    data = json.loads(json.dumps(sc.model_dump(mode="json")))
    data["beacons"] = []
    with pytest.raises(ValueError, match=r"at least 3 \[\[beacons\]\]"):
        Scenario.from_dict(data)


def test_warnings_are_printed_once_and_per_robot_ones_aggregated(capsys) -> None:
    cli._SHOWN.clear()
    cli._warn([f"robot {i}: |phi_dot| reached 12 rad/s" for i in range(300)]
              + ["simulation.store_every = 5000 exceeds the 600 steps"])
    cli._warn(["run: simulation.store_every = 5000 exceeds the 600 steps"])  # after the run
    err = capsys.readouterr().err.splitlines()
    assert err == ["coopdiag: warning: robot 0: |phi_dot| reached 12 rad/s (and 299 more "
                   "robots)", "coopdiag: warning: simulation.store_every = 5000 exceeds the "
                   "600 steps"]


@pytest.fixture
def tcp_server():
    """``serve(reply)``: a TCP server on 127.0.0.1 in a thread that sends ``reply`` to each
    connection (b"" sends nothing and keeps it open); its address; closed at the end."""
    import threading

    servers: list[socket.socket] = []
    held: list[socket.socket] = []

    def serve(reply: bytes) -> str:
        srv = socket.create_server(("127.0.0.1", 0))
        servers.append(srv)

        def loop() -> None:
            while True:
                try:
                    conn, _ = srv.accept()
                except OSError:  # closed
                    return
                held.append(conn)
                if reply:
                    with contextlib.suppress(OSError):
                        conn.sendall(reply)

        threading.Thread(target=loop, daemon=True).start()
        return f"tcp://127.0.0.1:{srv.getsockname()[1]}"

    yield serve
    for s in servers + held:
        s.close()


@pytest.mark.parametrize(("reply", "says"), [
    # 8 bytes of 'A' announce a 4.7e18-byte message: Dask itself would try to allocate it
    (b"A" * 64 + b"HTTP/1.1 400 Bad Request\r\n\r\n", "it is not a Dask scheduler"),
    ((2**33).to_bytes(8, "little") + b"\0" * 8, "it is not a Dask scheduler"),  # 8 GB
    (b"", "did not answer as a Dask scheduler within 0.3 s"),
])
def test_a_port_that_is_not_a_dask_scheduler_is_bad_input(short: Path, tmp_path: Path,
                                                           capsys, tcp_server, reply: bytes,
                                                           says: str) -> None:
    out = tmp_path / "camp"
    address = tcp_server(reply)
    assert cli.main(["campaign", str(short), "--runs", "1", "--out", str(out),
                     "--scheduler", address, "--connect-timeout", "0.3"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"coopdiag: error: --scheduler {address}: ")
    assert says in err and "MemoryError" not in err
    assert not out.exists()
