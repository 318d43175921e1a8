"""``read_log``: a recorded log of any format of ``io/logs/formats.py`` -> TeamLog."""

from __future__ import annotations

import os
from pathlib import Path

from coopdiag.errors import LogFormatError
from coopdiag.fusion.records import TeamLog
from coopdiag.io.logs.assemble import assemble_team_log
from coopdiag.io.logs.formats import find_log_format
from coopdiag.logs.team import TeamConfig

__all__ = ["TEAM_FILE_NAME", "default_team_file", "read_log"]

#: The team file ``coopdiag run --record`` writes beside the bag's data.
TEAM_FILE_NAME = "team.toml"


def default_team_file(path: str | os.PathLike[str]) -> Path | None:
    """The team file that comes with a log: ``LOG/team.toml`` when it exists."""
    p = Path(path) / TEAM_FILE_NAME
    return p if p.is_file() else None


def _check_regular(p: Path) -> None:
    """Refuse a log that is, or holds, a pipe, device or socket (reading it may never end)."""
    import stat

    if not p.exists():
        return  # the readers say it is missing
    entries = [p] if not p.is_dir() else [f for f in p.rglob("*") if not f.is_dir()]
    for f in entries:
        try:
            mode = f.stat().st_mode
        except OSError:
            continue  # a dangling link: the readers say what is missing
        if not stat.S_ISREG(mode):
            kind = ("a character device" if stat.S_ISCHR(mode) else "a block device"
                    if stat.S_ISBLK(mode) else "a pipe" if stat.S_ISFIFO(mode) else
                    "a socket" if stat.S_ISSOCK(mode) else "not a regular file")
            raise LogFormatError(f"{f}: is {kind}, not a regular file; give a log saved "
                                 "on disk")

def read_log(path: str | os.PathLike[str], team: TeamConfig | str | os.PathLike[str] | None
             = None, *, warn: bool = True) -> TeamLog:
    """Read a recorded team log.

    Parameters
    ----------
    path : path-like
        A log of a registered format (:mod:`~coopdiag.io.logs.formats`, the first that
        recognises it): a ROS bag (rosbag2 folder, ``.mcap``, ``.db3``, ROS 1 ``.bag``), a
        folder of bags (merged in time order), or a folder of tables (``docs/logs.md``,
        Tables).
    team : TeamConfig or path-like, optional
        The team file (or its path); default ``path/team.toml``.
    warn : bool
        Emit what was dropped or looks wrong as :class:`~coopdiag.errors.LogWarning`
        (always kept in ``TeamLog.notes``).

    Returns
    -------
    TeamLog
        Streams sorted by time, cleaned of NaN, absurd, late and duplicated messages
        (counted in ``dropped``).

    Raises
    ------
    LogFormatError
        No format recognises the path, the log cannot be read as the team file describes
        it (see :func:`~coopdiag.io.logs.rosbag.read_bags`,
        :func:`~coopdiag.io.logs.tables.read_tables`), or no robot is heard.
    ScenarioError
        An invalid team file.
    """
    from coopdiag.io.team_file import load_team

    p = Path(path)
    _check_regular(p)
    if team is None:
        found = default_team_file(p)
        if found is None:
            raise LogFormatError(
                f"{p}: no team file given and no {TEAM_FILE_NAME} in it; pass the team file "
                "(docs/logs.md, Team file)"
            )
        team = found
    cfg = team if isinstance(team, TeamConfig) else load_team(team)
    got = find_log_format(p).read(p, cfg)
    return assemble_team_log(got.streams, got.ranges, got.team, source=got.source,
                             names=got.names, warn=warn)
