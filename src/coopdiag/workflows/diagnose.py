"""Diagnose a recorded team and write its output set: ``coopdiag diagnose``.

:func:`diagnose_recording` reads the team file and the log (:func:`coopdiag.io.logs.read_log`),
fuses and diagnoses it (:func:`coopdiag.logs.pipeline.diagnose_log`) and writes
``results.nc``, ``metrics.json``, the figures, ``report.html`` and ``diagnostics.mcap``
(:func:`coopdiag.report.log_output.write_log_outputs`). It prints nothing (the command line
prints the findings, docs/architecture.md).
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coopdiag._validation import read_config_text
from coopdiag._version import __version__
from coopdiag.io.logs import read_log
from coopdiag.io.team_file import load_team
from coopdiag.logs.pipeline import diagnose_log
from coopdiag.logs.result import LogDiagnosis
from coopdiag.workflows._checks import check_out, check_path

__all__ = ["DiagnosedLog", "diagnose_recording"]


@dataclass(frozen=True)
class DiagnosedLog:
    """What :func:`diagnose_recording` found and wrote.

    Attributes
    ----------
    diagnosis : LogDiagnosis
        The per-robot findings, the fused poses and the series.
    directory : pathlib.Path
        The output directory.
    files : tuple of str
        The files written into it (``manifest.json`` last).
    seconds : float
        Time of the fusion, the diagnosis and the writing (s; after reading the log).
    """

    diagnosis: LogDiagnosis
    directory: Path
    files: tuple[str, ...]
    seconds: float


def diagnose_recording(
    log: str | os.PathLike[str],
    team: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    version: str = __version__,
    title: str | None = None,
    command: Sequence[str] = ("coopdiag", "diagnose"),
) -> DiagnosedLog:
    """Localize and diagnose a recorded team; write its output set into ``out``.

    Parameters
    ----------
    log : path-like
        The recording: a rosbag2 folder, an MCAP file or a folder of tables (docs/logs.md).
    team : path-like
        Its team file (robot names, models, topics, ``[observer]``, ``[diagnosis]``).
    out : path-like
        Output directory, published as a whole; checked before the log is read (not a
        file, writable, nothing but a coopdiag output set in it).
    version : str
        The coopdiag version named in the report and the manifest; default this package's.
    title : str, optional
        The report's title; default ``"coopdiag diagnose: <log name>"``.
    command : sequence of str
        The command line, recorded in ``manifest.json``.

    Returns
    -------
    DiagnosedLog

    Raises
    ------
    ArgumentError
        ``log``, ``team`` or ``out`` is not a path, or ``out`` is a file or not writable.
    IntegrityError
        ``out`` holds files coopdiag did not write.
    ScenarioError
        The team file is invalid.
    LogFormatError
        The log cannot be read as the team file describes it.
    """
    check_path(log, "log")
    check_path(team, "team")
    from coopdiag.report.log_output import LOG_REPLACEABLE

    check_out(out, LOG_REPLACEABLE)
    team_config = load_team(team)
    recorded = read_log(log, team_config)
    t0 = time.perf_counter()
    diag = diagnose_log(recorded, team_config)
    from coopdiag.report.log_output import write_log_outputs

    written = write_log_outputs(
        out, diag, title=title or f"coopdiag diagnose: {Path(log).name}", version=version,
        team_toml=read_config_text(Path(team), "team"),
        beacons=np.asarray(recorded.beacons, dtype=float), command=tuple(command))
    return DiagnosedLog(diag, Path(out), written.files, time.perf_counter() - t0)
