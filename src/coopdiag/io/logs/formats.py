"""The log containers ``read_log`` reads: one table of readers.

Each entry (:class:`LogFormat`) says how a path is recognised, which function decodes it
into raw chunks (:class:`DecodedLog`, cleaned by
:func:`~coopdiag.io.logs.assemble.assemble_team_log` as every format is) and the phrase
that describes it in ``coopdiag diagnose --help`` and in the error for a path no entry
recognises. :func:`~coopdiag.io.logs.read.read_log` takes the first entry, in
registration order, that recognises the path.

**Adding a container** is a reader module in ``io/logs/`` and one
:func:`register_log_format` call at the end of this module. A tabular container (one file
holding several tables, a database, ...) gives its tables to
:func:`~coopdiag.io.logs.tables.decode_tables`, which decodes them exactly as a folder of
tables is decoded (columns of ``docs/logs.md``, "Tables").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from coopdiag.errors import ArgumentError, LogFormatError
from coopdiag.io.logs.assemble import RawRanges, RawStream
from coopdiag.logs.team import TeamConfig

__all__ = ["DecodedLog", "LogFormat", "find_log_format", "formats_help", "log_formats",
           "register_log_format", "unregister_log_format"]


@dataclass(frozen=True)
class DecodedLog:
    """What a reader returns: raw chunks for ``assemble_team_log``.

    Attributes
    ----------
    streams, ranges : lists of chunks
        :class:`~coopdiag.io.logs.assemble.RawStream`, ``RawRanges``.
    source : str
        A description of what was read (kept in ``TeamLog.source``).
    team : TeamConfig
        The team file, completed by the log when the format carries part of it (the
        tables' ``beacons``), else the one given.
    names : bool
        Whether range ends may be robot names besides node ids.
    """

    streams: list[RawStream]
    ranges: list[RawRanges]
    source: str
    team: TeamConfig
    names: bool = False


@dataclass(frozen=True)
class LogFormat:
    """One entry of the reader table.

    Attributes
    ----------
    name : str
    recognises : callable
        ``recognises(path) -> bool`` for an existing path; cheap (no decoding).
    read : callable
        ``read(path, team) -> DecodedLog``; raises LogFormatError naming what is wrong.
    help : str
        A noun phrase, e.g. ``"a folder of tables (...)"``, for ``diagnose --help`` and
        the error for an unrecognised path.
    """

    name: str
    recognises: Callable[[Path], bool]
    read: Callable[[Path, TeamConfig], DecodedLog]
    help: str


_FORMATS: dict[str, LogFormat] = {}


def register_log_format(fmt: LogFormat) -> LogFormat:
    """Add a container to the table (``read_log`` and ``diagnose --help`` then know it).

    Raises
    ------
    ArgumentError
        The name is empty or already registered.
    """
    if not fmt.name or fmt.name in _FORMATS:
        raise ArgumentError(f"register_log_format: the name {fmt.name!r} is empty or already "
                            f"registered ({sorted(_FORMATS)}); choose another")
    _FORMATS[fmt.name] = fmt
    return fmt


def unregister_log_format(name: str) -> None:
    """Remove a registered container (for tests and plug-ins that undo themselves)."""
    if _FORMATS.pop(name, None) is None:
        raise ArgumentError(f"unregister_log_format: no format {name!r}; the formats are "
                            f"{', '.join(_FORMATS)}")


def log_formats() -> tuple[LogFormat, ...]:
    """The registered containers, in the order ``read_log`` tries them."""
    return tuple(_FORMATS.values())


def formats_help() -> str:
    """What a LOG argument may be, from the table (``coopdiag diagnose --help``)."""
    helps = [f.help for f in _FORMATS.values()]
    return "; ".join(helps)


def find_log_format(path: Path) -> LogFormat:
    """The first registered container that recognises ``path``.

    Raises
    ------
    LogFormatError
        No such path, or no container recognises it (the message lists them).
    """
    if not path.exists():
        raise LogFormatError(f"{path}: no such file or folder")
    for fmt in _FORMATS.values():
        if fmt.recognises(path):
            return fmt
    raise LogFormatError(f"{path}: " + "; ".join(f"not {f.help}" for f in _FORMATS.values()))


def _recognise_bags(path: Path) -> bool:
    from coopdiag.io.logs.rosbag import bags_at

    return bool(bags_at(path))


def _read_bags(path: Path, team: TeamConfig) -> DecodedLog:
    from coopdiag.io.logs.rosbag import read_bags

    streams, ranges, source = read_bags(path, team)
    return DecodedLog(streams, ranges, source, team)


def _recognise_tables(path: Path) -> bool:
    from coopdiag.io.logs.tables import is_table_folder

    return is_table_folder(path)


def _read_tables(path: Path, team: TeamConfig) -> DecodedLog:
    from coopdiag.io.logs.tables import read_tables

    streams, ranges, source, team = read_tables(path, team)
    return DecodedLog(streams, ranges, source, team, names=True)


# the readers are imported on first use: ``coopdiag --help`` needs only the phrases
register_log_format(LogFormat(
    "tables", _recognise_tables, _read_tables,
    "a folder of tables (odometry, commands, imu, truth, ranges, beacons as .csv or "
    ".parquet)",
))
register_log_format(LogFormat(
    "rosbag", _recognise_bags, _read_bags,
    "a ROS bag (a rosbag2 folder with metadata.yaml, a .mcap/.db3 or a ROS 1 .bag file) "
    "or a folder holding some",
))
