"""The reader table: ``read_log`` dispatches through it, a tabular container reuses the
table decoding, and ``coopdiag diagnose --help`` is derived from it."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from coopdiag import cli
from coopdiag.errors import ArgumentError, LogFormatError
from coopdiag.io.logs import read_log
from coopdiag.io.logs.formats import (
    DecodedLog,
    LogFormat,
    find_log_format,
    formats_help,
    log_formats,
    register_log_format,
    unregister_log_format,
)
from coopdiag.io.logs.tables import TABLES, decode_tables
from coopdiag.logs.team import TeamConfig


def _tables() -> dict[str, pd.DataFrame]:
    t = np.arange(4) * 0.5
    return {
        "odometry": pd.DataFrame({"t": np.r_[t[::-1], t], "robot": ["a"] * 4 + ["2"] * 4,
                                  "x": np.r_[t[::-1], -t], "y": 1.0, "yaw": 0.1, "vx": 0.5,
                                  "vy": 0.0, "wz": 0.0}),
        "commands": pd.DataFrame({"t": t, "robot": "a", "effort_0": t, "effort_1": 1.0}),
        "imu": pd.DataFrame({"t": t, "robot": 1, "gyro_z": 0.2, "ax": 0.0, "ay": t}),
        "ranges": pd.DataFrame({"t": [0.0, 0.1, 0.2], "from": ["a", "1", "b"],
                                "to": ["101", "b", "103"], "range": [3.0, 4.0, 5.0],
                                "variance": [0.01, np.nan, 0.02]}),
    }


def _write(folder: Path, tables: dict[str, pd.DataFrame]) -> Path:
    folder.mkdir()
    for name, df in tables.items():
        df.to_csv(folder / f"{name}.csv", index=False)
    return folder

_HELP = "one CSV holding every table (a `table` column names each row's)"


def _read_one_csv(path: Path, team: TeamConfig) -> DecodedLog:
    """A toy container: every table in one CSV, decoded by the shared table decoding."""
    df = pd.read_csv(path)
    groups = {str(n): g.drop(columns="table").dropna(axis=1, how="all")
              for n, g in df.groupby("table")}

    def table(name: str) -> tuple[Path, Any] | None:
        return None if name not in groups else (Path(f"{path.name}[{name}]"), groups[name])

    streams, ranges, read, team = decode_tables(table, team)
    return DecodedLog(streams, ranges, f"{path} (one CSV: {', '.join(read)})", team, names=True)


@pytest.fixture
def one_csv() -> Iterator[LogFormat]:
    fmt = register_log_format(LogFormat(
        "one-csv", lambda p: p.is_file() and p.suffix == ".csv", _read_one_csv, _HELP))
    try:
        yield fmt
    finally:
        unregister_log_format("one-csv")
    assert "one-csv" not in [f.name for f in log_formats()]


def test_the_builtin_formats_and_their_order() -> None:
    # the built-ins first, in this order (a format added in its own module comes after)
    assert [f.name for f in log_formats()][:2] == ["tables", "rosbag"]


def test_a_registered_container_is_read_and_listed(
    one_csv: LogFormat, bags: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tabs = _tables()
    folder = _write(tmp_path / "tab", tabs)
    one = tmp_path / "log.csv"
    pd.concat([df.assign(table=n) for n, df in tabs.items()], ignore_index=True).to_csv(
        one, index=False)
    assert find_log_format(one) is one_csv and find_log_format(folder).name == "tables"
    a, b = read_log(folder, bags.team()), read_log(one, bags.team())
    assert "one CSV: log.csv[odometry]" in b.source
    assert a.robots == b.robots and a.dropped == b.dropped
    for sa, sb in zip(a.streams, b.streams, strict=True):
        assert sa.odometry is not None and sb.odometry is not None
        np.testing.assert_array_equal(sa.odometry.pose, sb.odometry.pose)
        assert (sa.commands is None) == (sb.commands is None)
        if sa.commands is not None and sb.commands is not None:
            np.testing.assert_array_equal(sa.commands.values, sb.commands.values)
    for field in ("t", "src", "dst", "range", "variance"):
        np.testing.assert_array_equal(getattr(a.ranges, field), getattr(b.ranges, field))
    # the shared decoding's checks name the container's label
    bad = pd.concat([df.assign(table=n) for n, df in tabs.items() if n != "imu"]
                    + [tabs["imu"].drop(columns="ay").assign(table="imu")], ignore_index=True)
    bad.to_csv(one, index=False)
    with pytest.raises(LogFormatError, match=r"log\.csv\[imu\]: missing column\(s\) ay"):
        read_log(one, bags.team())
    # the error for an unknown path and diagnose --help list it, from the table
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(LogFormatError, match="not one CSV holding every table"):
        read_log(tmp_path / "x.txt", bags.team())
    assert _HELP in formats_help()
    assert cli.main(["diagnose", "--help"]) == 0
    assert "`table` column" in " ".join(capsys.readouterr().out.split())


def test_help_and_errors_come_from_the_table(bags: Any, tmp_path: Path) -> None:
    help_text = formats_help()
    assert all(f.help in help_text for f in log_formats())
    assert all(n in help_text for n in TABLES)
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(LogFormatError) as err:
        read_log(tmp_path, bags.team())
    assert all(f"not {f.help}" in str(err.value) for f in log_formats())
    with pytest.raises(ArgumentError, match="already registered"):
        register_log_format(log_formats()[0])
    with pytest.raises(ArgumentError, match="no format 'nope'"):
        unregister_log_format("nope")
