"""The ``coopdiag`` command line (docs/outputs.md): ``demo``, ``run``, ``analyze``, ``campaign``,
``diagnose``.

``main(argv)`` parses, calls the library, writes files and returns the exit status:

* 0 on success;
* 2 on bad input, with the reason (one line; a scenario file with several problems gets one
  line per problem): a usage error, a missing or unreadable file, an invalid scenario
  (:class:`~coopdiag.errors.ScenarioError`), any coopdiag error that is a ``ValueError``
  (e.g. :class:`~coopdiag.errors.DimensionError`, :class:`~coopdiag.errors.UIOConditionError`)
  and a certified-infeasible observer design (:class:`~coopdiag.errors.InfeasibleLMIError`:
  the scenario's observer parameters admit no design). Nothing is written then.
* 1 on an internal failure (any other exception), with the traceback and a one-line reason.
* 130 on Ctrl-C, with one line (for a campaign: how many runs are saved), no traceback.

Before any work ``run`` and ``campaign`` estimate the memory and time a run needs
(:func:`coopdiag.simulation.limits.estimate_run`) and refuse (exit 2, with the estimate
and the limit) above ``--max-memory`` / ``--max-time`` / ``--max-runs``. Settings that make
a run meaningless are printed as warnings.

Progress bars are shown only when standard output is a terminal. ``demo`` and ``run`` print
every warning of the report (the ``warnings`` of ``metrics.json``) on standard error, one
line each, ``coopdiag: warning: <run>: <text>``.
"""

from __future__ import annotations

import os
import re
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from coopdiag._cli_guards import (
    MAX_MEMORY,
    MAX_RUNS,
    MAX_TIME,
    BadInputError,
    InterruptedRunError,
)
from coopdiag._cli_guards import check_limits as _check_limits
from coopdiag._cli_guards import check_seed as _check_seed
from coopdiag._cli_guards import default_out as _default_out
from coopdiag.cli_live import register as _register_live
from coopdiag.errors import ArgumentError, CoopdiagError, FolderLockedError, InfeasibleLMIError

if TYPE_CHECKING:  # the CLI imports the library lazily (start-up time); types only here
    from coopdiag.simulation.result import SimulationResult
    from coopdiag.simulation.scenario import Scenario

__all__ = ["app", "main"]

_HELP = ("Cooperative fault diagnosis of multi-robot teams (UIO + fast adaptive fault "
         "estimation, cooperative localization).")


def _app_help() -> str:
    """The top-level help: what coopdiag does and the robot kinds of the model registry."""
    from coopdiag.models.registry import robot_kind, robot_kind_names

    names = robot_kind_names()
    width = max(len(n) for n in names)
    rows = "\n".join(f"  {n:<{width}}  {robot_kind(n).description}" for n in names)
    # "\b": click keeps the paragraph's line breaks (one model per line, never re-wrapped)
    return f"{_HELP}\n\n\b\nRobot models (model = ... in scenario and team files):\n{rows}"


app = typer.Typer(
    name="coopdiag",
    help=_HELP,
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def _version_callback(value: bool) -> None:
    if value:
        print(f"coopdiag {_version()}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", help="Print the version and exit.",
                                          callback=_version_callback, is_eager=True)] = False,
) -> None:
    """Cooperative fault diagnosis of multi-robot teams."""


def _err_console() -> Console:
    return Console(stderr=True, highlight=False, soft_wrap=True)


#: Warnings printed by this invocation (each is printed once, not again after the run).
_SHOWN: set[str] = set()


def _warn(warnings: Sequence[str]) -> None:
    """Print each warning once; more than 3 differing only in the robot number as one."""
    groups: dict[str, list[str]] = {}
    for w in warnings:
        if w in _SHOWN or w.split(": ", 1)[-1] in _SHOWN:
            continue
        _SHOWN.add(w)
        groups.setdefault(re.sub(r"\brobot \d+\b", "robot #", w), []).append(w)
    for same in groups.values():  # a few robots: each its own line; more: one line
        lines = same if len(same) <= 3 else [f"{same[0]} (and {len(same) - 1:,} more robots)"]
        for line in lines:
            _err_console().print(f"coopdiag: warning: {line}", markup=False)


def _version() -> str:
    from coopdiag._version import __version__

    return __version__


def _is_tty() -> bool:
    try:
        return bool(sys.stdout.isatty())
    except (AttributeError, ValueError):
        return False


def _console() -> Console:
    # Wide enough for the analysis tables when the output is captured (not a terminal).
    return Console(width=None if _is_tty() else 110, highlight=False)


@contextmanager
def _progress(enabled: bool) -> Iterator[Callable[[str, float], None]]:
    """Yield ``update(description, fraction)``; a rich progress bar only if ``enabled``."""
    if not enabled:
        yield lambda _desc, _frac: None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("{task.description:<34}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
        TimeElapsedColumn(), transient=True,
    ) as bar:
        task = bar.add_task("starting", total=1.0)

        def update(desc: str, frac: float) -> None:
            bar.update(task, description=desc, completed=min(max(frac, 0.0), 1.0))

        yield update


def _load_scenario(path: Path, anchors: bool = True) -> Any:
    """Read the scenario; with ``anchors``, refuse its beacons' geometry naming the file."""
    from coopdiag.errors import DegenerateGeometryError, ScenarioError
    from coopdiag.simulation.scenario import Scenario

    if not path.exists():
        raise BadInputError(f"{path}: no such scenario file")
    if path.is_dir():
        raise BadInputError(f"{path}: is a directory, expected a scenario TOML file")
    sc = Scenario.from_toml(path)
    if anchors and sc.beacons:
        from coopdiag.analysis.localizability import check_anchor_geometry

        try:
            check_anchor_geometry(np.array([b.position for b in sc.beacons], dtype=float))
        except DegenerateGeometryError as exc:
            raise ScenarioError(f"{path}: beacons: {str(exc).removeprefix('anchors: ')}"
                                ) from None
    return sc


#: Longest --connect-timeout (s): an hour; inf or huge values overflow the socket timeout.
MAX_CONNECT_TIMEOUT = 3600.0


def _check_out(out: Path, output_set: Sequence[str] | None = None,
               resume_marker: str | None = None) -> None:
    """Refuse a bad --out now; ``output_set``: the exact names of the command's set;
    ``resume_marker``: the file a folder the command adds to must hold (campaign.json)."""
    if output_set is not None or resume_marker is not None:  # refuse now, not after the run
        from coopdiag.io.atomic import OutputTransaction
        from coopdiag.io.lock import LOCK_NAME

        if out.is_dir():
            check = OutputTransaction(out, replaceable=output_set or ())
            if output_set is not None:
                check.check_replaceable()
            if resume_marker is not None:
                check.check_resumable(resume_marker, own=(LOCK_NAME,))
    if out.exists() and not out.is_dir():
        raise BadInputError(f"--out {out}: exists and is not a directory; choose a directory")
    p = out.absolute().parent
    while not p.exists():
        p = p.parent
    if not p.is_dir():
        raise BadInputError(f"--out {out}: {p} is a file, not a directory")
    for d in (p, out) if out.is_dir() else (p,):
        if not os.access(d, os.W_OK | os.X_OK):
            raise BadInputError(f"--out {out}: no permission to write in {d}; choose another "
                                "directory")
    from coopdiag.io.atomic import _create_temp_file

    try:  # access() can say yes on a read-only mount or to root: try it
        _create_temp_file(p, "write-test").unlink()
    except OSError as exc:
        raise BadInputError(f"--out {out}: cannot write in {p} ({exc.strerror}); choose "
                            "another directory") from None


def _simulate(
    scenario: Scenario, seed: int, progress: Callable[[float], None] | None,
    stream: Any = None,
) -> SimulationResult:
    from coopdiag.simulation.engine import simulate

    if progress is None:
        return simulate(scenario, seed=seed, stream=stream)

    def steps(done: int, total: int) -> None:
        progress(done / total if total else 1.0)

    return simulate(scenario, seed=seed, progress=steps, stream=stream)


def _run_streamed(sc: Scenario, seed: int, out: Path, console: Console) -> int:
    """``run --stream``: the series streamed into ``out`` as .npy files, with metrics.json
    and scenario.toml, published as a whole (nothing under ``out`` if the run fails)."""
    from coopdiag.io.atomic import OutputTransaction, atomic_write_text
    from coopdiag.io.metrics import validate_metrics, write_metrics
    from coopdiag.io.scenario_file import scenario_to_toml
    from coopdiag.report.output import STREAM_OUTPUT_FILES

    tty = _is_tty()
    with _progress(tty) as update, OutputTransaction(
            out, command=["coopdiag", *sys.argv[1:]], version=_version(),
            replaceable=STREAM_OUTPUT_FILES) as tx:
        update("simulating (streamed to disk)", 0.0)

        def cb(frac: float) -> None:
            update("simulating (streamed to disk)", 0.9 * float(frac))

        res = _simulate(sc, seed, cb if tty else None, stream=tx)
        update("metrics", 0.9)
        metrics = validate_metrics(res.metrics())
        write_metrics(metrics, tx.path("metrics.json"))
        atomic_write_text(tx.path("scenario.toml"), scenario_to_toml(sc))
        update("writing the manifest", 0.95)
    files = sorted(p.name for p in out.iterdir())
    console.print(escape(f"streamed the run into {out}/: {len(files)} files, "
                         f"{sum(p.stat().st_size for p in out.iterdir()) / 1e6:.0f} MB "
                         "(series as .npy, listed in series.json; metrics.json)"))
    for note in res.notes:
        if note.startswith("diverged at"):
            _warn([note])
    _print_warnings(metrics, "")
    console.print(f"wall time of the run (after the observer design): {res.wall_time_s:.2f} s")
    return 0


def _summary(console: Console, out: Path, files: Sequence[str], metrics: dict[str, Any],
             targets: Any) -> None:
    from coopdiag.report.html import bound_text, format_value
    from coopdiag.report.targets import evaluate_targets

    _heading(console, "Targets")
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
    console.print(table)
    console.print(escape(f"wrote {len(files)} files into {out}/: " + ", ".join(files)))


def _print_warnings(metrics: dict[str, Any], label: str) -> None:
    """Every warning of the report, one line each on standard error."""
    from coopdiag.report.output import run_warnings

    _warn(run_warnings(metrics, label))


def _run_and_write(
    runs: dict[str, Scenario], seed: int, out: Path, title: str, console: Console,
    record: Path | None = None,
) -> int:
    from coopdiag.report.output import write_outputs

    tty = _is_tty()
    results: dict[str, SimulationResult] = {}
    n = len(runs)
    with _progress(tty) as update:
        for i, (label, sc) in enumerate(runs.items()):
            name = label or "run"
            update(f"simulating {name}", i / (n + 1))

            def cb(frac: float, i: int = i, name: str = name) -> None:
                update(f"simulating {name}", (i + float(frac)) / (n + 1))

            results[label] = _simulate(sc, seed, cb if tty else None)
            for note in getattr(results[label], "notes", ()):
                if note.startswith("diverged at"):
                    _warn([f"{name}: {note}"])
        update("writing outputs", n / (n + 1))
        written = write_outputs(out, results, title=title, version=_version(),
                                on_file=lambda f: update(f"writing {f}", n / (n + 1)),
                                command=["coopdiag", *sys.argv[1:]])
        if record is not None:
            from coopdiag.io.logs.bag_writer import write_recording

            update("recording the sensor streams", n / (n + 1))
            write_recording(record, results[""])
        update("done", 1.0)
    _summary(console, out, written.files, written.metrics, written.targets)
    if record is not None:
        console.print(escape(f"recorded the team's sensor streams as a rosbag2 (MCAP) folder "
                             f"with its team file: {record}/"))
    _print_warnings(written.metrics, "" if len(results) > 1 else next(iter(results)))
    walls = ", ".join(f"{k or 'run'} {r.wall_time_s:.2f} s" for k, r in results.items())
    console.print(f"wall time per run (after the observer design): {walls}")
    return 0


@app.command()
def demo(
    out: Annotated[Path, typer.Option("--out", help="Output directory.")] = Path("out/demo"),
) -> int:
    """Run the paper scenario three ways (nominal, faulty, faulty with fault-tolerant
    control) and write results.nc, metrics.json, the figures and report.html."""
    from coopdiag.report.output import DEMO_OUTPUT_FILES
    from coopdiag.simulation.scenario import Scenario

    _check_out(out, output_set=DEMO_OUTPUT_FILES)
    paper = Scenario.paper()
    faulty = paper.with_overrides({"control.fault_tolerant": False})
    runs = {
        "nominal": faulty.nominal(),
        "faulty": faulty,
        "faulty_ftc": faulty.with_overrides({"control.fault_tolerant": True}),
    }
    return _run_and_write(runs, paper.simulation.seed, out,
                          "coopdiag demo: the paper scenario", _console())


@app.command()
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
    sc = _load_scenario(scenario)
    _check_seed(seed)
    out_dir = out if out is not None else _default_out(scenario)
    from coopdiag.report.output import RUN_OUTPUT_FILES, STREAM_OUTPUT_FILES

    _check_out(out_dir, output_set=STREAM_OUTPUT_FILES if stream else RUN_OUTPUT_FILES)
    if stream and record is not None:
        raise BadInputError("--record: not with --stream (a recording holds the whole run "
                            "in memory); record a shorter or smaller run")
    _warn(_check_limits(sc, max_memory=max_memory, max_time=max_time, stream=stream))
    if record is not None and record.exists():
        raise BadInputError(f"--record {record}: exists; a recording goes into a new folder")
    s = sc.simulation.seed if seed is None else seed
    if stream:
        return _run_streamed(sc, s, out_dir, _console())
    return _run_and_write({"": sc}, s, out_dir, f"coopdiag run: {scenario.name}", _console(),
                          record=record)


# ---------------------------------------------------------------------------- analyze


def _modes_text(modes: Any) -> str:
    m = np.asarray(modes)
    if m.size == 0:
        return "none"
    parts = []
    for z in m:
        z = complex(z)
        parts.append(f"{z.real:.4g}" if abs(z.imag) < 1e-12 else f"{z.real:.4g}{z.imag:+.4g}j")
    return ", ".join(parts)


def _heading(console: Console, text: str) -> None:
    console.print()
    console.print(escape(text), style="bold", markup=True)


def _print_observability(console: Console, scenario: Scenario) -> None:
    from coopdiag.analysis import kalman_decomposition, observability, robot_observability
    from coopdiag.analysis.lpv import DEFAULT_PHIDOT_GRID
    from coopdiag.models.registry import output_sets
    from coopdiag.simulation.inspection import model_groups

    used = scenario.sensors.outputs
    for label, model, robots in model_groups(scenario):
        _heading(console, f"Observability of {label}, robots {robots}: rank of O "
                 f"(worst case over phi_dot in [{min(DEFAULT_PHIDOT_GRID):g}, "
                 f"{max(DEFAULT_PHIDOT_GRID):g}] rad/s)")
        t = Table()
        t.add_column("outputs")
        t.add_column("rank O", justify="right")
        t.add_column("observable")
        t.add_column("unobservable modes")
        for name, desc, C in output_sets(model):
            rep = robot_observability(model, C)
            mark = " (this scenario)" if name == used else ""
            t.add_row(escape(f"{name}{mark}: {desc}"), f"{rep.min_rank} of {rep.n}",
                      "yes" if rep.observable_everywhere else "no",
                      escape(_modes_text(rep.worst.unobservable_modes)))
        console.print(t)
        names = list(model.state_names)
        kd = kalman_decomposition(model.A(0.0), model.B(0.0), model.C_paper)
        r = kd.n_observable
        if kd.permutation is not None:
            x1 = [names[i] for i in kd.permutation[:r]]
            x2 = [names[i] for i in kd.permutation[r:]]
        else:
            x1, x2 = [f"z{i}" for i in range(r)], [f"z{i}" for i in range(r, len(names))]
        sub = observability(kd.A11, kd.C1)
        _heading(console, f"Subsystem split with the paper's outputs (Kalman decomposition "
                 f"(5)-(8), {label}, phi_dot = 0)")
        t2 = Table()
        t2.add_column("part")
        t2.add_column("states")
        t2.add_column("observability")
        t2.add_row("x1, observable", escape("[" + ", ".join(x1) + "]"),
                   f"rank {sub.rank} of {sub.n}")
        t2.add_row("x2, unobservable", escape("[" + ", ".join(x2) + "]"),
                   escape(f"modes {_modes_text(kd.report.unobservable_modes)} "
                          "(integrators): cured by cooperative localization"))
        console.print(t2)


def _print_localizability(console: Console, scenario: Scenario) -> None:
    from coopdiag.analysis.localizability import localizability
    from coopdiag.simulation.inspection import initial_positions, initial_range_pairs

    pos = initial_positions(scenario)
    beacons, pairs = initial_range_pairs(scenario, pos)
    n = pos.shape[0]
    _heading(console, f"Localizability of the team at t = 0: {n} robots, {beacons.shape[0]} "
             f"beacons, {pairs.shape[0]} range equation{'s' if pairs.shape[0] != 1 else ''} within "
             f"{scenario.communication.range:g} m")
    t = Table()
    t.add_column("test")
    t.add_column("result")
    if beacons.shape[0] == 0:
        t.add_row("rigorous", "not localizable: without beacons the ranges fix the team only "
                  "up to a rigid motion; add at least 3 non-collinear beacons")
        console.print(t)
        return
    sigma = float(scenario.ranging.sigma)
    rep = localizability(beacons, n, pairs, positions=pos, sigma=sigma if sigma > 0 else None)
    rule = rep.paper_rule
    t.add_row("paper's rule (Algorithm 1 as printed)",
              escape(f"{'resolved' if rule.resolved else 'not resolved'} (branch "
                     f"{rule.branch}, u = {rule.unknowns}, e = {rule.equations})"))
    t.add_row("rigorous: equations / unknowns",
              f"{rep.n_equations} / {rep.n_unknowns} (2 per robot)")
    t.add_row("rigorous: range Jacobian rank", f"{rep.jacobian_rank} of {rep.n_unknowns}")
    t.add_row("rigorous: locally unique", "yes" if rep.locally_unique else "no")
    g = rep.globally_unique
    t.add_row("rigorous: globally unique (anchored rigidity)",
              "not decided (graph too large)" if g is None else ("yes" if g else "no"))
    for robot, why in rep.unlocalizable:
        t.add_row(f"robot {robot}: not localizable", escape(why))
    for robot in rep.ambiguous:
        t.add_row(f"robot {robot}: ambiguous", "a mirror image fits the ranges exactly")
    for robot in rep.near_degenerate_robots:
        t.add_row(f"robot {robot}: near-degenerate", "a mirror image nearly fits the ranges")
    console.print(t)
    for reason in rep.reasons:
        console.print(escape(f"  - {reason}"))


def _print_observers(console: Console, scenario: Scenario) -> None:
    from coopdiag.models.registry import output_sets
    from coopdiag.observers.robot import observer_conditions
    from coopdiag.simulation.inspection import model_groups

    ob = scenario.observer
    for label, model, _robots in model_groups(scenario):
        sets = output_sets(model)
        conds = [
            observer_conditions(model, C, sigma=ob.sigma, mu=ob.mu, decay=ob.decay,
                                n_phi=ob.n_phi, phidot_max=ob.phidot_max)
            for _, _, C in sets
        ]
        _heading(console, f"UIO (16)-(17) and FAFE (19)-(23) conditions, {label}")
        t = Table()
        t.add_column("condition")
        for name, _, _ in sets:
            t.add_column(name, justify="center")
        keys: list[str] = []
        for c in conds:
            keys.extend(k for k in c.holds if k not in keys)
        for k in keys:
            t.add_row(escape(k), *[("[green]holds[/]" if c.holds[k] else "[red]fails[/]")
                                   if k in c.holds else "-" for c in conds])
        t.add_row("[bold]UIO exists[/]", *["yes" if c.uio_exists else "no" for c in conds])
        t.add_row("[bold]UIO + FAFE exist[/]",
                  *["yes" if c.fafe_exists else "no" for c in conds])
        console.print(t)
        for (name, _, _), c in zip(sets, conds, strict=True):
            if c.fafe_exists:
                console.print(escape(
                    f"  {name}: FAFE LMI feasible, margin {c.margin:.3g} (< 0: holds), "
                    f"eta {c.eta:.2g}, LMI solve time {c.solve_time:.3f} s "
                    f"(solver {c.values.get('solver', '?')})"
                ))
            for reason in c.reasons:
                console.print(escape(f"  {name}: {reason}"))


@app.command()
def analyze(
    scenario: Annotated[Path | None, typer.Argument(help="Scenario TOML file.")] = None,
    paper: Annotated[bool, typer.Option("--paper", help="Analyze the paper's scenario.")]
    = False,
) -> int:
    """Observability, subsystem split, localizability and UIO/FAFE existence of a scenario."""
    from coopdiag.simulation.scenario import Scenario

    if paper == (scenario is not None):
        raise BadInputError("analyze: give either a SCENARIO.toml or --paper (exactly one)")
    sc = Scenario.paper() if scenario is None else _load_scenario(scenario, anchors=False)
    console = _console()
    name = "the paper's scenario" if scenario is None else str(scenario)
    console.print(escape(f"coopdiag {_version()} analyze: {name}"), style="bold")
    t0 = time.perf_counter()
    _print_observability(console, sc)
    _print_localizability(console, sc)
    _print_observers(console, sc)
    console.print(f"analysis took {time.perf_counter() - t0:.2f} s")
    return 0


# ---------------------------------------------------------------------------- campaign


def _fault_kinds(text: str) -> tuple[str, ...]:
    """``--fault-kinds abrupt,ramp`` as names of the fault-kind registry."""
    from coopdiag.diagnosis.fault_kinds import fault_kind_names
    from coopdiag.models.registry import choices_text

    kinds = tuple(k.strip() for k in text.split(","))
    known = fault_kind_names()
    bad = [k for k in kinds if k not in known]
    if bad or len(set(kinds)) != len(kinds):
        raise BadInputError(f"--fault-kinds {text}: expected distinct names among "
                            f"{choices_text(known)}, comma-separated")
    return kinds


@app.command()
def campaign(
    scenario: Annotated[Path, typer.Argument(help="Scenario TOML file (the base of every run).")],
    runs: Annotated[int, typer.Option("--runs", help="Number of runs.")],
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="Address of a running Dask scheduler (tls://host:port, or "
        "tcp:// on this machine); default: a LocalCluster on this machine.")] = None,
    insecure: Annotated[bool, typer.Option(
        "--insecure", help="Allow plain tcp:// to another host (Dask sends pickles: "
        "anyone on the path can run code).")] = False,
    connect_timeout: Annotated[float, typer.Option(
        "--connect-timeout", help="Seconds to wait for the scheduler.")] = 5.0,
    max_memory: Annotated[str, typer.Option("--max-memory", help="Refuse a campaign "
                                            "estimated to need more memory.")] = MAX_MEMORY,
    max_time: Annotated[str, typer.Option("--max-time", help="Refuse a campaign estimated "
                                          "to take longer (s, min, h, d).")] = MAX_TIME,
    max_runs: Annotated[int, typer.Option("--max-runs", help="Refuse more runs.")]
    = MAX_RUNS,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Campaign folder (default out/<scenario name>-campaign).")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Campaign seed.")] = 0,
    workers: Annotated[int, typer.Option("--workers", help="LocalCluster workers.")] = 2,
    fault_free_share: Annotated[float, typer.Option(
        "--fault-free-share", help="Share of runs without a fault.")] = 0.2,
    min_magnitude: Annotated[float, typer.Option(
        "--min-magnitude", help="Smallest sampled fault size |f| (N m).")] = 2.0,
    max_magnitude: Annotated[float, typer.Option(
        "--max-magnitude", help="Largest sampled fault size |f| (N m).")] = 8.0,
    fault_kinds: Annotated[str, typer.Option(
        "--fault-kinds", help="Comma-separated fault kinds to sample from uniformly (kinds "
        "of the fault-kind registry: abrupt, ramp, intermittent, ...).")] = "abrupt",
) -> int:
    """Run a Monte-Carlo fault campaign on Dask; resumable (re-run to finish what is missing).

    Each run draws its seed and fault (robot, actuator, size, onset) from the campaign seed;
    its metrics become one row of runs.parquet. summary.json holds the detection rate,
    false-alarm rate, detection delay and estimation error with 95 % confidence intervals
    and the ROC curve of the residual test; roc.png plots it.
    """
    from dataclasses import asdict
    from functools import partial

    from coopdiag.diagnosis.campaign_stats import campaign_roc, summarize_campaign
    from coopdiag.io.atomic import atomic_write_bytes
    from coopdiag.io.campaign_store import CampaignStore, campaign_identity
    from coopdiag.io.scenario_file import scenario_to_toml
    from coopdiag.report.campaign import plot_roc
    from coopdiag.report.figures import FigureSpec, render_png
    from coopdiag.simulation.inspection import shared_actuators
    from coopdiag.simulation.montecarlo import (
        FaultSampling,
        campaign_run,
        check_scheduler,
        run_campaign,
        sample_runs,
    )

    if runs < 1:
        raise BadInputError(f"--runs {runs}: expected a positive number of runs")
    if max_runs < 1:
        raise BadInputError(f"--max-runs {max_runs}: expected a positive number of runs")
    if runs > max_runs:
        raise BadInputError(f"--runs {runs:,}: more than the limit of {max_runs:,} runs "
                            "(--max-runs); pass a larger --max-runs to allow it")
    _check_seed(seed)
    if not 0 < connect_timeout <= MAX_CONNECT_TIMEOUT:  # also refuses nan and inf
        raise BadInputError(f"--connect-timeout {connect_timeout}: expected seconds in "
                            f"(0, {MAX_CONNECT_TIMEOUT:g}]")
    if scheduler is None and workers < 1:
        raise BadInputError(f"--workers {workers}: expected at least 1 worker process")
    if scheduler is not None:
        check_scheduler(scheduler, insecure=insecure)
    sc = _load_scenario(scenario)
    out_dir = out if out is not None else _default_out(scenario, "-campaign")
    _check_out(out_dir, resume_marker="campaign.json")
    # on a remote cluster the workers' memory is theirs; its time is still ours to wait
    _warn(_check_limits(sc.nominal(), runs=runs, workers=workers if scheduler is None else runs,
                        max_memory=max_memory if scheduler is None else "1e30",
                        max_time=max_time))
    kinds = _fault_kinds(fault_kinds)
    try:
        sampling = FaultSampling(fault_free_share=fault_free_share,
                                 magnitude=(min_magnitude, max_magnitude), kinds=kinds)
    except ArgumentError as exc:  # name the flags, not the dataclass fields
        raise BadInputError(_as_flags(str(exc))) from None
    specs = sample_runs(runs, n_robots=sc.n_robots, n_actuators=shared_actuators(sc),
                        duration=sc.simulation.duration, sampling=sampling, seed=seed)
    identity = campaign_identity(scenario_to_toml(sc), seed, asdict(sampling))
    from coopdiag.diagnosis.campaign_stats import row_problem

    fresh = not out_dir.exists()  # then a failure before any run removes what we created
    # the lock is held to the end, even on a crash
    store = CampaignStore(out_dir, identity, lock=True, check_row=row_problem)
    try:
        console = _console()
        if store.quarantined:
            n_runs = sum(q.startswith("runs/") for q in store.quarantined)
            what = [f"redoing {n_runs} run(s)"] if n_runs else []
            if any(q.startswith("campaign.json") for q in store.quarantined):
                what.append("campaign.json written again")
            console.print(escape(
                f"quarantined {len(store.quarantined)} damaged file(s) into {out_dir}/"
                f"quarantine/ ({' and '.join(what)}): " + "; ".join(store.quarantined)))
        done = store.done()
        missing = sum(1 for s in specs if s.run_id not in done)
        console.print(f"campaign: {runs} runs, {runs - missing} already done, {missing} to run")
        t0 = time.perf_counter()
        tty = _is_tty()
        with _progress(tty and missing > 0) as update:

            def say(msg: str) -> None:
                if not tty:
                    console.print(escape(msg))
                update(msg, 0.0)

            from coopdiag._cli_guards import campaign_eta

            run_times: list[float] = []

            def on_row(row: Mapping[str, Any]) -> None:
                store.write_row(row)
                if isinstance(row.get("wall_time_s"), (int, float)):
                    run_times.append(float(row["wall_time_s"]))

            def tick(k: int, n: int) -> None:
                el = time.perf_counter() - t0
                eta = campaign_eta(run_times, n - k, workers if scheduler is None else 1)
                update(f"run {k}/{n}, {eta}", k / n)
                if not tty and (k == n or k % max(1, n // 10) == 0):
                    console.print(f"{k}/{n} runs done, {el:.0f} s elapsed, {eta}")

            try:
                run_campaign(partial(campaign_run, sc), specs, done=done,
                             on_row=on_row, scheduler=scheduler, n_workers=workers,
                             progress=tick, connect_timeout=connect_timeout, status=say)
            except KeyboardInterrupt:
                saved = len(store.done() & {s.run_id for s in specs})
                raise InterruptedRunError(
                    f"interrupted; {saved} of {runs} runs saved in {out_dir}; run the same "
                    "command to resume") from None
            except Exception as exc:  # e.g. the scheduler does not answer: leave nothing
                if fresh and not store.done() and _is_bad_input(exc):
                    import shutil

                    store.close()
                    shutil.rmtree(out_dir, ignore_errors=True)
                raise
        rows = store.rows(runs)
        summary = summarize_campaign(rows)
        roc = campaign_roc(rows)
        record: dict[str, Any] = {"summary": summary.as_dict(),
                                  "roc": None if roc is None else roc.as_dict()}
        if roc is not None:
            spec = FigureSpec("roc", "ROC", "Residual test over thresholds",
                              lambda ax: plot_roc(ax, roc.false_alarm_rate, roc.detection_rate,
                                                  roc.threshold,
                                                  operating_threshold=roc.threshold_in_use),
                              size=(6.5, 5.0))
            atomic_write_bytes(out_dir / "roc.png", render_png(spec))
        store.consolidate(runs, record)
        _print_campaign(console, summary, out_dir, time.perf_counter() - t0)
    finally:
        store.close()
    return 0


#: FaultSampling's fields as ``campaign``'s flags set them.
_SAMPLING_FLAGS = {"FaultSampling.fault_free_share": "--fault-free-share",
                   "FaultSampling.magnitude": "--min-magnitude / --max-magnitude",
                   "FaultSampling.kinds": "--fault-kinds"}


def _as_flags(message: str) -> str:
    for field, flag in _SAMPLING_FLAGS.items():
        message = message.replace(field, flag)
    return message


def _print_campaign(console: Console, summary: Any, out: Path, wall: float) -> None:
    _heading(console, "Campaign summary (95 % confidence intervals)")
    table = Table()
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_column("interval", justify="right")
    table.add_column("n", justify="right")
    for label, est in (
        ("detection rate", summary.detection_rate),
        ("false-alarm rate (runs with any)", summary.false_alarm_rate),
        ("isolation rate (of detected)", summary.isolation_rate),
        ("detection delay (s)", summary.detection_delay_s),
        ("relative fault-size error", summary.estimation_error),
    ):
        lo = "-" if np.isnan(est.low) else f"{est.low:.4g}"
        hi = "-" if np.isnan(est.high) else f"{est.high:.4g}"
        val = "-" if np.isnan(est.value) else f"{est.value:.4g}"
        table.add_row(label, val, f"[{lo}, {hi}]", str(est.n))
    console.print(table)
    console.print(f"runs: {summary.n_runs} ({summary.n_faulty} faulty, {summary.n_fault_free} "
                  f"fault-free, {summary.n_failed} failed); took {wall:.1f} s")
    console.print(escape(f"wrote {out}/runs.parquet, summary.json, roc.png, runs/"))


# ---------------------------------------------------------------------------- diagnose


def _team_path(log: Path, config: Path | None) -> Path:
    if config is not None:
        if not config.exists():  # a pipe or device exists: load_team names what it is
            raise BadInputError(f"--config {config}: no such team file")
        return config
    if log.is_dir() and (log / "team.toml").exists():
        return log / "team.toml"
    raise BadInputError(f"{log}: no team file; give --config TEAM.toml (or put team.toml "
                        "in the log directory)")


def _load_team(path: Path) -> Any:
    from coopdiag.io.team_file import load_team  # type: ignore[import-not-found,unused-ignore]

    return load_team(path)


def _read_log(path: Path, team: Any) -> Any:
    from coopdiag.io.logs import read_log  # type: ignore[import-not-found,unused-ignore]

    return read_log(path, team)


def _fuse(log: Any, team: Any) -> Any:
    from coopdiag.fusion import fuse  # type: ignore[attr-defined,unused-ignore]

    return fuse(log, team)


def _print_findings(console: Console, diag: Any) -> None:
    _heading(console, "Diagnosis per robot")
    table = Table()
    for col in ("robot", "model", "diagnosed", "alarm (log clock)", "since start", "isolated",
                "size"):
        table.add_column(col)
    # the log's clock is often epoch time: also show the time since the log's first sample
    start = float(diag.time[0]) if len(diag.time) else 0.0
    untrusted = set(getattr(diag.fusion, "untrusted", ()))
    for name, model, f in zip(diag.robots, diag.models, diag.findings, strict=True):
        alarm = "-" if not f.diagnosed else (
            f"{f.first_alarm:.3f} s" if f.first_alarm is not None else "no")
        found = [(a.actuator, a.size, a.start) for a in f.faults] or [(f.actuator, f.size, None)]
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
    console.print(table)
    for w in diag.warnings:
        console.print(escape(f"warning: {w}"))


@app.command()
def diagnose(
    log: Annotated[Path, typer.Argument(help="Recorded log (bag directory, MCAP or tables).")],
    out: Annotated[Path, typer.Option("--out", help="Output directory.")],
    config: Annotated[Path | None, typer.Option(
        "--config", help="Team file (default: LOG/team.toml when LOG is a directory).")]
    = None,
) -> int:
    """Localize and diagnose a recorded team; write results.nc, metrics.json, the figures,
    report.html and diagnostics.mcap (open it in Foxglove beside the log)."""
    from coopdiag.logs.pipeline import diagnose_log
    from coopdiag.report.log_output import write_log_outputs

    if not log.exists():
        raise BadInputError(f"{log}: no such log")
    from coopdiag._validation import read_config_text
    from coopdiag.report.log_output import LOG_REPLACEABLE

    team_path = _team_path(log, config)
    _check_out(out, output_set=LOG_REPLACEABLE)
    team = _load_team(team_path)
    recorded = _read_log(log, team)
    console = _console()
    t0 = time.perf_counter()
    diag = diagnose_log(recorded, team, fuse=_fuse)
    beacons = np.asarray(recorded.beacons, dtype=float)
    written = write_log_outputs(out, diag, title=f"coopdiag diagnose: {log.name}",
                                version=_version(), team_toml=read_config_text(team_path, "team"),
                                beacons=beacons, command=("coopdiag", *sys.argv[1:]))
    _print_findings(console, diag)
    console.print(escape(f"wrote {len(written.files)} files into {out}/: "
                         + ", ".join(written.files)))
    console.print(f"diagnosis took {time.perf_counter() - t0:.2f} s")
    return 0


_register_live(app)  # agent, monitor, live (coopdiag.cli_live)


# ---------------------------------------------------------------------------- main


def _is_bad_input(exc: BaseException) -> bool:
    return isinstance(exc, (BadInputError, FolderLockedError)) or (
        isinstance(exc, CoopdiagError) and isinstance(exc, (ValueError, InfeasibleLMIError))
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status (0 ok, 2 bad input, 1 internal failure).

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    _SHOWN.clear()
    app.info.help = _app_help()  # the registry may have grown since import
    err = Console(stderr=True, highlight=False, soft_wrap=True)
    try:
        rv = app(args=args, prog_name="coopdiag", standalone_mode=False)
    except typer.Exit as exc:
        return int(exc.exit_code)
    except typer.TyperException as exc:  # usage errors (exit_code 2) and the like
        show = getattr(exc, "show", None)
        if callable(show):
            show()
        else:
            err.print(f"coopdiag: error: {exc.format_message()}", markup=False)
        return int(exc.exit_code)
    except InterruptedRunError as exc:
        err.print(f"coopdiag: {exc}", markup=False)
        return 130
    except (typer.Abort, KeyboardInterrupt):
        err.print("coopdiag: interrupted (an unfinished output set is discarded)", markup=False)
        return 130
    except Exception as exc:
        if _is_bad_input(exc):
            err.print(f"coopdiag: error: {exc}", markup=False)
            return 2
        err.print(traceback.format_exc().rstrip(), markup=False)
        msg = str(exc).splitlines()[0] if str(exc) else ""
        err.print(f"coopdiag: internal error: {type(exc).__name__}: {msg}", markup=False)
        return 1
    if isinstance(rv, int) and not isinstance(rv, bool):
        if rv == 130:  # click turned a KeyboardInterrupt into this status, silently
            err.print("coopdiag: interrupted (an unfinished output set is discarded)",
                      markup=False)
        return rv
    return 0
