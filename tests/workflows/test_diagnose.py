"""``diagnose_recording``: its arguments are checked before the log is read."""

from __future__ import annotations

from pathlib import Path

import pytest

from coopdiag.errors import ArgumentError
from coopdiag.workflows import diagnose_recording


def test_out_and_paths_are_checked_before_the_log_is_read(tmp_path: Path) -> None:
    # no such log or team file: reading them first would raise ScenarioError / LogFormatError
    (tmp_path / "out").write_text("mine")
    with pytest.raises(ArgumentError, match=r"^out .*: exists and is not a directory"):
        diagnose_recording(tmp_path / "no-log", tmp_path / "no-team.toml", tmp_path / "out")
    with pytest.raises(ArgumentError, match=r"^log: expected a path .*received int 3"):
        diagnose_recording(3, tmp_path / "t.toml", tmp_path / "o")  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match=r"^team: expected a path"):
        diagnose_recording(tmp_path, None, tmp_path / "o")  # type: ignore[arg-type]
    assert (tmp_path / "out").read_text() == "mine" and not (tmp_path / "o").exists()
