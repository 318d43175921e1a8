"""Read a folder of tables (CSV or Parquet) for users without ROS.

The folder holds some of ``ranges``, ``odometry``, ``commands``, ``imu``, ``truth`` and
``beacons``, each as ``<name>.csv`` or ``<name>.parquet``; their columns are documented in
``docs/logs.md`` ("Tables"). Robots and nodes are named by the team file's robot name or
node id. Every table may have a ``log_time`` column (s, the time the row was recorded):
it orders the rows for the reorder buffer and is the clock with ``[time] source = "log"``;
without it ``t`` serves for both.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from coopdiag.errors import LogFormatError
from coopdiag.io.logs.assemble import RawRanges, RawStream
from coopdiag.logs.team import BeaconEntry, TeamConfig

__all__ = ["TABLES", "TableSource", "decode_tables", "is_table_folder", "read_tables"]

#: ``table(name) -> (label, DataFrame)`` or None: how a container hands its tables to
#: :func:`decode_tables`.
TableSource = Callable[[str], tuple[Path, Any] | None]

#: Table name -> required value columns (besides ``t`` and ``robot``).
TABLES: dict[str, tuple[str, ...]] = {
    "odometry": ("x", "y", "yaw", "vx", "vy", "wz"),
    "imu": ("gyro_z", "ax", "ay"),
    "truth": ("x", "y", "yaw"),
    "commands": (),  # vx, vy, wz (twist) or effort_0, effort_1, ... (effort)
    "ranges": ("from", "to", "range"),
    "beacons": ("id", "x", "y"),
}
_ROLE = {"odometry": "odom", "imu": "imu", "truth": "truth", "commands": "cmd"}


def _table_path(folder: Path, name: str) -> Path | None:
    for ext in (".parquet", ".csv"):
        p = folder / f"{name}{ext}"
        if p.is_file():
            return p
    return None


def is_table_folder(path: Path) -> bool:
    """Whether ``path`` is a folder holding at least one of the tables."""
    return path.is_dir() and any(_table_path(path, n) is not None for n in TABLES)


def _load(path: Path) -> Any:
    import pandas as pd

    try:
        if path.suffix == ".parquet":
            return pd.read_parquet(path)
        return pd.read_csv(path)
    except Exception as exc:  # pandas / pyarrow raise many types for bad files
        raise LogFormatError(f"{path}: cannot read the table ({type(exc).__name__}: {exc})"
                             ) from None


def _need(df: Any, cols: tuple[str, ...], path: Path) -> None:
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise LogFormatError(
            f"{path}: missing column(s) {', '.join(missing)}; the table has "
            f"{', '.join(map(str, df.columns))} (see docs/logs.md, Tables)"
        )


def _floats(df: Any, cols: list[str] | tuple[str, ...], path: Path) -> np.ndarray:
    try:
        return np.asarray(df[list(cols)].to_numpy(dtype=np.float64).reshape(len(df), len(cols)))
    except (TypeError, ValueError) as exc:
        raise LogFormatError(f"{path}: columns {', '.join(cols)} must be numbers ({exc})"
                             ) from None


def _times(df: Any, path: Path, team: TeamConfig) -> tuple[np.ndarray, np.ndarray]:
    t = _floats(df, ("t",), path)[:, 0]
    arrival = _floats(df, ("log_time",), path)[:, 0] if "log_time" in df.columns else t
    if team.time.source == "log":
        t = arrival
    return t, arrival


def _beacons(table: TableSource, team: TeamConfig) -> TeamConfig:
    got = table("beacons")
    if got is None:
        return team
    path, df = got
    _need(df, TABLES["beacons"], path)
    xy = _floats(df, ("x", "y"), path)
    given = {str(i): (float(x), float(y)) for i, (x, y) in zip(df["id"], xy, strict=True)}
    if not team.beacons:
        ids = [int(i) if isinstance(i, (int, np.integer)) else str(i) for i in df["id"]]
        beacons = [BeaconEntry(id=i, x=float(x), y=float(y))
                   for i, (x, y) in zip(ids, xy, strict=True)]
        return team.model_copy(update={"beacons": beacons})
    for b in team.beacons:
        pos = given.get(str(b.id))
        if pos is not None and not np.allclose(pos, (b.x, b.y), atol=1e-9):
            raise LogFormatError(
                f"{path}: beacon {b.id} at {pos}, the team file says ({b.x}, {b.y}); keep "
                "the positions in one place (drop the table or the [[beacons]] entries)"
            )
    return team


def read_tables(folder: Path, team: TeamConfig
                ) -> tuple[list[RawStream], list[RawRanges], str, TeamConfig]:
    """Decode the tables of ``folder`` (:func:`decode_tables` of its files).

    Parameters
    ----------
    folder : Path
    team : TeamConfig

    Returns
    -------
    streams, ranges : lists of chunks
    source : str
    team : TeamConfig
        The team file, with the beacons of ``beacons.csv`` when the file names none.

    Raises
    ------
    LogFormatError
        An unreadable table, a missing column, a robot the team file does not name, a
        beacon whose position disagrees with the team file.
    """

    def table(name: str) -> tuple[Path, Any] | None:
        path = _table_path(folder, name)
        return None if path is None else (path, _load(path))

    streams, ranges, read, team = decode_tables(table, team)
    return streams, ranges, f"{folder} (tables: {', '.join(read)})", team


def decode_tables(table: TableSource, team: TeamConfig
                  ) -> tuple[list[RawStream], list[RawRanges], list[str], TeamConfig]:
    """Decode tables, wherever they are stored: the shared part of every tabular container.

    Parameters
    ----------
    table : callable
        ``table(name) -> (label, frame)`` or None when the container has no table
        ``name`` (one of :data:`TABLES`), ``frame`` a pandas DataFrame with the columns of
        ``docs/logs.md`` (Tables), ``label`` a Path naming it in messages (its ``name`` in
        the chunks' sources). Called once per name, in the order the tables are decoded.
    team : TeamConfig

    Returns
    -------
    streams, ranges : lists of chunks
    read : list of str
        The labels' names of the tables read.
    team : TeamConfig
        The team file, with the beacons of the ``beacons`` table when the file names none.

    Raises
    ------
    LogFormatError
        As :func:`read_tables`.
    """
    team = _beacons(table, team)
    robot_of = {r.name: k for k, r in enumerate(team.robots)}
    robot_of.update({str(r.id): k for k, r in enumerate(team.robots)})
    streams: list[RawStream] = []
    ranges: list[RawRanges] = []
    read: list[str] = []
    for name, role in _ROLE.items():
        got = table(name)
        if got is None:
            continue
        path, df = got
        read.append(path.name)
        _need(df, ("t", "robot", *TABLES[name]), path)
        kind = ""
        cols: list[str] = list(TABLES[name])
        if name == "commands":
            effort = sorted((c for c in df.columns if str(c).startswith("effort_")),
                            key=lambda c: int(str(c).split("_", 1)[1]))
            if effort:
                cols, kind = [str(c) for c in effort], "effort"
            else:
                _need(df, ("vx", "vy", "wz"), path)
                cols, kind = ["vx", "vy", "wz"], "twist"
        t, arrival = _times(df, path, team)
        values = _floats(df, cols, path)
        who = df["robot"].astype(str).to_numpy()
        unknown = sorted(set(who) - set(robot_of))
        if unknown:
            raise LogFormatError(
                f"{path}: robot(s) {', '.join(unknown)} not in the team file; robots are "
                f"named by name or id: {', '.join(sorted(robot_of))}"
            )
        idx = np.array([robot_of[w] for w in who], dtype=np.intp)
        for k in np.unique(idx):
            m = idx == k
            streams.append(RawStream(int(k), role, t[m], arrival[m], values[m], kind,
                                     path.name))
    got = table("ranges")
    if got is not None:
        path, df = got
        read.append(path.name)
        _need(df, ("t", *TABLES["ranges"]), path)
        t, arrival = _times(df, path, team)
        var = _floats(df, ("variance",), path)[:, 0] if "variance" in df.columns else \
            np.full(len(df), np.nan)
        ranges.append(RawRanges(t, arrival, df["from"].astype(str).to_numpy(),
                                df["to"].astype(str).to_numpy(),
                                _floats(df, ("range",), path)[:, 0], var, path.name))
    return streams, ranges, read, team
