"""``coopdiag demo`` and ``coopdiag run``: parse, call :mod:`coopdiag.workflows.run`, print."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from coopdiag._cli_guards import MAX_MEMORY, MAX_TIME, BadInputError, check_limits, check_seed
from coopdiag._cli_guards import default_out as _default_out
from coopdiag.cli._app import (
    check_out,
    command_line,
    console,
    heading,
    is_tty,
    load_scenario,
    progress_bar,
    version,
    warn,
)

if TYPE_CHECKING:
    from coopdiag.report.targets import Target
    from coopdiag.simulation.scenario import Scenario

__all__ = ["demo", "run"]


def _summary(con: Console, out: Path, files: Sequence[str], metrics: Mapping[str, Any],
             targets: tuple[Target, ...]) -> None:
    from coopdiag.report.html import bound_text, format_value
    from coopdiag.report.targets import evaluate_targets

    heading(con, "Targets")
    demo = "nominal" in metrics
    table = Table()
    table.add_column("target")
    table.add_column("run")
    table.add_column("measured", justify="right")
    table.add_column("bound", justify="right")
    table.add_column("unit")
    table.add_column("result")
    for c in evaluate_targets(metrics, targets):
        verdict = {True: "[green]PASS[/]", False: "[red]FAIL[/]", None: "n/a"}[c.passed]
        if c.target.op == "info":
            verdict = "info"
        table.add_row(escape(c.target.description), c.target.source if demo else "this run",
                      escape(format_value(c.value)), escape(bound_text(c.target)),
                      escape(c.target.unit), verdict)
    con.print(table)
    con.print(escape(f"wrote {len(files)} files into {out}/: " + ", ".join(files)))


def _run_and_write(runs: dict[str, Scenario], seed: int, out: Path, title: str, con: Console,
                   record: Path | None = None) -> int:
    from coopdiag.workflows.run import run_and_write

    tty = is_tty()
    with progress_bar(tty) as update:
        done = run_and_write(runs, seed, out, title=title, version=version(),
                             command=command_line(), record=record,
                             progress=update if tty else None, warn=warn)
    _summary(con, out, done.files, done.metrics, done.targets)
    if record is not None:
        con.print(escape(f"recorded the team's sensor streams as a rosbag2 (MCAP) folder "
                         f"with its team file: {record}/"))
    warn(done.warnings)
    walls = ", ".join(f"{k or 'run'} {r.wall_time_s:.2f} s" for k, r in done.results.items())
    con.print(f"wall time per run (after the observer design): {walls}")
    return 0


def _run_streamed(sc: Scenario, seed: int, out: Path, con: Console) -> int:
    from coopdiag.workflows.run import run_streamed

    tty = is_tty()
    with progress_bar(tty) as update:
        done = run_streamed(sc, seed, out, version=version(), command=command_line(),
                            progress=update if tty else None)
    con.print(escape(f"streamed the run into {out}/: {len(done.files)} files, "
                     f"{done.size_bytes / 1e6:.0f} MB "
                     "(series as .npy, listed in series.json; metrics.json)"))
    for note in done.divergences:
        warn([note])
    warn(done.warnings)
    con.print(f"wall time of the run (after the observer design): "
              f"{done.result.wall_time_s:.2f} s")
    return 0


def demo(
    out: Annotated[Path, typer.Option("--out", help="Output directory.")] = Path("out/demo"),
) -> int:
    """Run the paper scenario three ways (nominal, faulty, faulty with fault-tolerant
    control) and write results.nc, metrics.json, the figures and report.html."""
    from coopdiag.report.output import DEMO_OUTPUT_FILES
    from coopdiag.workflows import demo_runs

    check_out(out, output_set=DEMO_OUTPUT_FILES)
    runs, seed = demo_runs()
    return _run_and_write(runs, seed, out, "coopdiag demo: the paper scenario", console())


def run(
    scenario: Annotated[Path, typer.Argument(help="Scenario TOML file.")],
    seed: Annotated[int | None, typer.Option("--seed", help="Seed (default: the file's).")]
    = None,
    out: Annotated[Path | None, typer.Option("--out", help="Output directory "
                                             "(default out/<scenario name>).")] = None,
    record: Annotated[Path | None, typer.Option(
        "--record", help="Also write the team's sensor streams (odometry, commands, IMU, "
        "ranges, truth) as a rosbag2 folder (MCAP) with its team.toml, for `diagnose`.")]
    = None,
    max_memory: Annotated[str, typer.Option("--max-memory", help="Refuse a run estimated "
                                            "to need more memory.")] = MAX_MEMORY,
    max_time: Annotated[str, typer.Option("--max-time", help="Refuse a run estimated to "
                                          "take longer (s, min, h, d).")] = MAX_TIME,
    stream: Annotated[bool, typer.Option(
        "--stream", help="Stream the run's series to disk in chunks (memory bounded by the "
        "chunk, for large teams): --out then holds them as .npy files (series.json lists "
        "them), metrics.json, scenario.toml and manifest.json; no results.nc, figures or "
        "report.html (they would load the whole run).")] = False,
) -> int:
    """Run one scenario and write results.nc, metrics.json, the figures, report.html and
    manifest.json (files, sizes, SHA-256, the command); with --stream the series as .npy
    files and metrics.json."""
    sc = load_scenario(scenario)
    check_seed(seed)
    out_dir = out if out is not None else _default_out(scenario)
    from coopdiag.report.output import RUN_OUTPUT_FILES, STREAM_OUTPUT_FILES

    check_out(out_dir, output_set=STREAM_OUTPUT_FILES if stream else RUN_OUTPUT_FILES)
    if stream and record is not None:
        raise BadInputError("--record: not with --stream (a recording holds the whole run "
                            "in memory); record a shorter or smaller run")
    warn(check_limits(sc, max_memory=max_memory, max_time=max_time, stream=stream))
    if record is not None and record.exists():
        raise BadInputError(f"--record {record}: exists; a recording goes into a new folder")
    s = sc.simulation.seed if seed is None else seed
    if stream:
        return _run_streamed(sc, s, out_dir, console())
    return _run_and_write({"": sc}, s, out_dir, f"coopdiag run: {scenario.name}", console(),
                          record=record)
