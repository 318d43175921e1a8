"""Folders of CSV / Parquet tables."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from coopdiag.errors import LogFormatError
from coopdiag.io.logs import read_log


def _write(folder: Path, ext: str, tables: dict[str, pd.DataFrame]) -> Path:
    folder.mkdir()
    for name, df in tables.items():
        if ext == "csv":
            df.to_csv(folder / f"{name}.csv", index=False)
        else:
            df.to_parquet(folder / f"{name}.parquet", index=False)
    return folder


def _tables() -> dict[str, pd.DataFrame]:
    t = np.arange(4) * 0.5
    return {
        "odometry": pd.DataFrame({"t": np.r_[t[::-1], t], "robot": ["a"] * 4 + ["2"] * 4,
                                  "x": np.r_[t[::-1], -t], "y": 1.0, "yaw": 0.1, "vx": 0.5,
                                  "vy": 0.0, "wz": 0.0}),
        "commands": pd.DataFrame({"t": t, "robot": "a", "effort_0": t, "effort_1": 1.0,
                                  "effort_2": 2.0}),
        "imu": pd.DataFrame({"t": t, "robot": 1, "gyro_z": 0.2, "ax": 0.0, "ay": t}),
        "ranges": pd.DataFrame({"t": [0.0, 0.1, 0.2, 0.2], "from": ["a", "1", "b", "b"],
                                "to": ["101", "b", "103", "103"], "range": [3.0, 4.0, 5.0, 5.0],
                                "variance": [0.01, np.nan, 0.02, 0.02]}),
        "truth": pd.DataFrame({"t": t, "robot": "b", "x": 1.0, "y": 2.0, "yaw": 0.0}),
    }


@pytest.mark.parametrize("ext", ["csv", "parquet"])
def test_tables_read(bags, tmp_path: Path, ext: str) -> None:
    folder = _write(tmp_path / "tab", ext, _tables())
    log = read_log(folder, bags.team())
    a, b = log.streams
    np.testing.assert_allclose(a.odometry.t, np.arange(4) * 0.5)  # sorted
    np.testing.assert_allclose(a.odometry.pose[:, 0], np.arange(4) * 0.5)
    np.testing.assert_allclose(b.odometry.pose[:, 0], -np.arange(4) * 0.5)
    assert a.commands.kind == "effort" and a.commands.values.shape == (4, 3)
    np.testing.assert_allclose(a.imu.accel[:, 1], np.arange(4) * 0.5)
    assert b.truth is not None and a.truth is None
    r = log.ranges
    assert r.src.tolist() == [3, 3, 4] and r.dst.tolist() == [0, 4, 2]
    assert log.dropped == {"duplicate": 1}
    assert np.isnan(r.variance[1]) and r.variance[2] == 0.02


def test_beacons_table_and_errors(bags, tmp_path: Path) -> None:
    tabs = _tables()
    tabs["beacons"] = pd.DataFrame({"id": [101, 102, 103], "x": [0.0, 10.0, 5.0],
                                    "y": [0.0, 0.0, 8.0]})
    folder = _write(tmp_path / "tab", "csv", tabs)
    log = read_log(folder, bags.team(beacons=[]))
    np.testing.assert_allclose(log.beacons, [[0, 0], [10, 0], [5, 8]])
    assert read_log(folder, bags.team()).n_beacons == 3  # agrees with the team file
    with pytest.raises(LogFormatError, match="beacon 102"):
        read_log(folder, bags.team(beacons=[{"id": 101, "x": 0.0, "y": 0.0},
                                            {"id": 102, "x": 9.0, "y": 0.0}]))
    tabs = _tables()
    tabs["imu"] = tabs["imu"].drop(columns=["ay"])
    with pytest.raises(LogFormatError, match=r"missing column\(s\) ay"):
        read_log(_write(tmp_path / "t2", "csv", tabs), bags.team())
    tabs = _tables()
    tabs["imu"]["robot"] = "zed"
    with pytest.raises(LogFormatError, match=r"robot.*zed.*not in the team file"):
        read_log(_write(tmp_path / "t3", "parquet", tabs), bags.team())


def test_gaps_and_log_time_in_tables(bags, tmp_path: Path) -> None:
    t = np.r_[np.arange(0, 5, 0.1), np.arange(65, 70, 0.1)]  # a minute without odometry
    odo = pd.DataFrame({"t": t, "log_time": t + 0.3, "robot": "a", "x": 0.0, "y": 0.0,
                        "yaw": 0.0, "vx": 0.0, "vy": 0.0, "wz": 0.0})
    folder = _write(tmp_path / "tab", "csv", {"odometry": odo})
    with pytest.warns(Warning, match=r"1 gap\(s\).*the longest 60\.1 s"):
        log = read_log(folder, bags.team())
    np.testing.assert_allclose(log.streams[0].odometry.t, t)
    log = read_log(folder, bags.team(time={"source": "log"}), warn=False)
    np.testing.assert_allclose(log.streams[0].odometry.t, t + 0.3)
    assert any("never heard in the log: b" in n for n in log.notes)
