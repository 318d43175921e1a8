"""``coopdiag diagnose``: parse, call :func:`coopdiag.workflows.diagnose.diagnose_recording`,
print the findings."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from coopdiag._cli_guards import BadInputError
from coopdiag.cli._app import check_out, command_line, console, heading, version
from coopdiag.io.logs.formats import formats_help

if TYPE_CHECKING:
    from coopdiag.logs.result import LogDiagnosis

__all__ = ["diagnose"]


def _team_path(log: Path, config: Path | None) -> Path:
    if config is not None:
        if not config.exists():  # a pipe or device exists: load_team names what it is
            raise BadInputError(f"--config {config}: no such team file")
        return config
    if log.is_dir() and (log / "team.toml").exists():
        return log / "team.toml"
    raise BadInputError(f"{log}: no team file; give --config TEAM.toml (or put team.toml "
                        "in the log directory)")


def _print_findings(con: Console, diag: LogDiagnosis) -> None:
    heading(con, "Diagnosis per robot")
    table = Table()
    for col in ("robot", "model", "diagnosed", "alarm (log clock)", "since start", "isolated",
                "size"):
        table.add_column(col)
    # the log's clock is often epoch time: also show the time since the log's first sample
    start = float(diag.time[0]) if len(diag.time) else 0.0
    untrusted = set(diag.fusion.untrusted)
    for name, model, f in zip(diag.robots, diag.models, diag.findings, strict=True):
        alarm = "-" if not f.diagnosed else (
            f"{f.first_alarm:.3f} s" if f.first_alarm is not None else "no")
        found: list[tuple[int | None, float | None, float | None]] = (
            [(a.actuator, a.size, a.start) for a in f.faults] or [(f.actuator, f.size, None)])
        for k, (act, size, t0) in enumerate(found):  # one row per finding
            when = alarm if t0 is None or k == 0 else f"{t0:.3f} s"
            t_on = f.first_alarm if k == 0 else t0
            since = "-" if t_on is None else f"{t_on - start:.2f} s"
            table.add_row(escape(name) if k == 0 else "", escape(model) if k == 0 else "",
                          (("yes" if f.diagnosed else escape(f.status))
                           + (" (localization untrusted)" if name in untrusted else ""))
                          if k == 0 else "",
                          when, since, "-" if act is None else str(act),
                          "-" if size is None else f"{size:.4g}")
    con.print(table)
    for w in diag.warnings:
        con.print(escape(f"warning: {w}"))


def diagnose(
    log: Annotated[Path, typer.Argument(help=f"Recorded log: {formats_help()}.")],
    out: Annotated[Path, typer.Option("--out", help="Output directory.")],
    config: Annotated[Path | None, typer.Option(
        "--config", help="Team file (default: LOG/team.toml when LOG is a directory).")]
    = None,
) -> int:
    """Localize and diagnose a recorded team; write results.nc, metrics.json, the figures,
    report.html and diagnostics.mcap (open it in Foxglove beside the log)."""
    from coopdiag.report.log_output import LOG_REPLACEABLE
    from coopdiag.workflows.diagnose import diagnose_recording

    if not log.exists():
        raise BadInputError(f"{log}: no such log")
    team_path = _team_path(log, config)
    check_out(out, output_set=LOG_REPLACEABLE)
    done = diagnose_recording(log, team_path, out, version=version(),
                              title=f"coopdiag diagnose: {log.name}", command=command_line())
    con = console()
    _print_findings(con, done.diagnosis)
    con.print(escape(f"wrote {len(done.files)} files into {out}/: " + ", ".join(done.files)))
    con.print(f"diagnosis took {done.seconds:.2f} s")
    return 0
