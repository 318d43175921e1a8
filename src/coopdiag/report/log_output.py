"""Write the output set of a diagnosed log, all or nothing (``coopdiag diagnose``).

``results.nc`` (:mod:`coopdiag.io.log_results`), ``metrics.json``
(:meth:`~coopdiag.logs.result.LogDiagnosis.metrics`, written by
:func:`coopdiag.io.metrics.write_metrics`), one PNG per figure
(:func:`~coopdiag.report.log_figures.log_figure_set`), ``report.html``
(:func:`~coopdiag.report.html.render_report`) and ``diagnostics.mcap``
(:mod:`coopdiag.io.diagnostics_mcap`), staged and published like a simulation's output set
(:class:`~coopdiag.io.atomic.OutputTransaction`, see :mod:`coopdiag.report.output`).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from coopdiag.io.atomic import OutputTransaction, atomic_write_bytes, atomic_write_text
from coopdiag.io.diagnostics_mcap import write_diagnostics_mcap
from coopdiag.io.log_results import write_log_results
from coopdiag.io.metrics import validate_metrics, write_metrics
from coopdiag.logs.result import LogDiagnosis
from coopdiag.report.figures import render_png
from coopdiag.report.html import render_report
from coopdiag.report.log_figures import log_figure_set
from coopdiag.report.output import OutputSet

__all__ = ["LOG_OUTPUT_FILES", "LOG_REPLACEABLE", "write_log_outputs"]

#: The fixed files of a log's output set (figures come in between).
LOG_OUTPUT_FILES: tuple[str, ...] = ("results.nc", "metrics.json", "report.html",
                                     "diagnostics.mcap")
#: Exact names a log's set written without a manifest may hold (the fixed figures).
LOG_REPLACEABLE: tuple[str, ...] = (*LOG_OUTPUT_FILES, "trajectories.png",
                                    "position_error.png", "residuals.png")


def _notes(diag: LogDiagnosis) -> list[str]:
    t_start = float(diag.time[0])

    def at(t: float) -> str:
        """A log-clock time, with the time since the log's first output sample."""
        return f"{t:.3f} s (t0 + {t - t_start:.2f} s)"

    notes = [f"Log: {diag.source or '(unnamed)'}; {diag.n_robots} robots, "
             f"{diag.time.size} output times over {diag.time[-1] - diag.time[0]:.2f} s "
             f"(log clock t0 = {diag.time[0]:.3f} .. {diag.time[-1]:.3f} s)."]
    for name, model, f in zip(diag.robots, diag.models, diag.findings, strict=True):
        if not f.diagnosed:
            notes.append(f"{name} ({model}): {f.status}.")
        elif f.faults:
            names = diag.actuator_names[diag.robots.index(name)]
            for a in f.faults:
                eff = "" if a.effectiveness is None else f", effectiveness {a.effectiveness:.3g}"
                size = "n/a" if a.size is None else f"{a.size:.4g}"
                act = names[a.actuator] if a.actuator < len(names) else str(a.actuator)
                notes.append(f"{name} ({model}): fault isolated to actuator {a.actuator} "
                             f"({act}) from {at(a.start)} to {at(a.end)}, estimated size "
                             f"{size}{eff}.")
            if f.episodes:
                notes.append(f"{name}: {len(f.episodes)} residual alarm episode(s), the "
                             f"first at {at(f.episodes[0][0])}.")
        elif f.detected and f.first_alarm is not None:
            eff = "" if f.effectiveness is None else f", effectiveness {f.effectiveness:.3g}"
            size = "n/a" if f.size is None else f"{f.size:.4g}"
            where = ("no actuator isolated" if f.actuator is None else
                     f"isolated to actuator {f.actuator}, estimated size {size}{eff}")
            notes.append(f"{name} ({model}): alarm at {at(f.first_alarm)}, "
                         f"{len(f.episodes)} episode(s), {where}.")
        else:
            notes.append(f"{name} ({model}): diagnosed, no alarm.")
        if name in diag.fusion.untrusted:
            notes.append(f"{name}: localization UNTRUSTED (its ranges contradict its fused "
                         "estimate; positions, calibration and the diagnosis built on them "
                         "may be confidently wrong, see the warnings).")
        src = diag.settings.get("sources", {}).get(name)
        if src:
            notes.append(f"{name}: " + "; ".join(src) + ".")
    notes.extend(f"Warning: {w}" for w in diag.warnings)
    return notes


def write_log_outputs(
    out: str | os.PathLike[str],
    diag: LogDiagnosis,
    *,
    title: str,
    version: str,
    team_toml: str = "",
    beacons: Any = None,
    dpi: int = 110,
    on_file: Callable[[str], None] | None = None,
    command: tuple[str, ...] = ("coopdiag", "diagnose"),
) -> OutputSet:
    """Write a diagnosed log's output set into ``out`` (module docstring).

    Parameters
    ----------
    out : path-like
        Output directory (created if missing; files of the same names replaced).
    diag : LogDiagnosis
    title : str
        Report title.
    version : str
        coopdiag version.
    team_toml : str
        The team file's text (stored in ``results.nc`` and shown in the report).
    beacons : array_like, optional
        Beacon positions for the trajectory figure.
    dpi : int
        Figure resolution.
    on_file : callable, optional
        Called with each file name once it is staged.
    command : tuple of str
        The command line, recorded in ``manifest.json``.

    Returns
    -------
    OutputSet
        ``targets`` is empty (a log has none).

    Raises
    ------
    NotADirectoryError
        If ``out`` exists and is not a directory.
    """
    metrics = validate_metrics(diag.metrics())
    files: list[str] = []

    def staged(name: str) -> None:
        files.append(name)
        if on_file is not None:
            on_file(name)

    with OutputTransaction(out, command=command, version=version,
                           replaceable=LOG_REPLACEABLE) as tx:
        write_log_results(diag, tx.path("results.nc"), team_toml=team_toml)
        staged("results.nc")
        write_metrics(metrics, tx.path("metrics.json"))
        staged("metrics.json")
        figs: list[tuple[str, str, str, bytes]] = []
        for spec in log_figure_set(diag, beacons):
            png = render_png(spec, dpi=dpi)
            atomic_write_bytes(tx.path(f"{spec.name}.png"), png)
            figs.append((spec.name, spec.title, spec.caption, png))
            staged(f"{spec.name}.png")
        page = render_report(
            title=title, metrics=metrics, figures=figs, scenario_toml=team_toml, seed=None,
            version=version, targets=(), notes=_notes(diag), config_title="Team file",
            config_note="The team file the log was diagnosed with.",
        )
        atomic_write_text(tx.path("report.html"), page)
        staged("report.html")
        write_diagnostics_mcap(diag, tx.path("diagnostics.mcap"))
        staged("diagnostics.mcap")
    files.append("manifest.json")
    return OutputSet(Path(out), tuple(files), metrics, ())
