"""Defects found by the issue-12 audit (devices as input, never-injected faults, the
unicycle advice, campaign folders, messages). In-process through ``cli.main``."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

from coopdiag import cli
from coopdiag._validation import read_config_text
from coopdiag.errors import ScenarioError
from coopdiag.io.team_file import load_team


def _no_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*a: Any, **k: Any) -> None:
        pytest.fail("the command simulated although its input was refused")

    monkeypatch.setattr(cli, "_simulate", boom)


@pytest.fixture
def fifo(tmp_path: Path) -> Path:
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this platform")
    p = tmp_path / "pipe.toml"
    os.mkfifo(p)
    return p


@pytest.mark.parametrize("command", [["run"], ["analyze"], ["campaign", "--runs", "2"]])
@pytest.mark.parametrize("source", ["/dev/zero", "fifo"])
def test_a_device_or_pipe_is_refused_unread(command: list[str], source: str, fifo: Path,
                                            tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    _no_simulation(monkeypatch)
    path = str(fifo) if source == "fifo" else source
    if not Path(path).exists():
        pytest.skip(f"no {path} here")
    args = [command[0], path, *command[1:]]
    if command[0] != "analyze":
        args += ["--out", str(tmp_path / "o")]
    assert cli.main(args) == 2  # a FIFO without a writer must not block, /dev/zero not fill
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a regular file" in err, err
    assert ("a pipe" if source == "fifo" else "a character device") in err
    assert not (tmp_path / "o").exists()


def test_the_team_reader_is_the_same_guarded_reader(fifo: Path) -> None:
    with pytest.raises(ScenarioError, match="is a pipe, not a regular file; give the team"):
        load_team(fifo)


def test_the_reader_never_reads_past_the_limit(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    p = tmp_path / "s.toml"
    p.write_text("x = 1\n" + "# pad\n" * 100)
    reads: list[int] = []
    real = os.fdopen

    def spy(*a: Any, **k: Any) -> Any:
        fh = real(*a, **k)
        orig = fh.read

        def read(n: int = -1) -> bytes:
            reads.append(n)
            return orig(n)

        fh.read = read
        return fh

    monkeypatch.setattr(os, "fdopen", spy)
    with pytest.raises(ScenarioError, match="more than 50 bytes; a scenario file is at most"):
        read_config_text(p, "scenario", 50)
    assert reads == [51]
    assert read_config_text(p, "scenario").startswith("x = 1")
