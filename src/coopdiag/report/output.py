"""Write a run's results folder (docs/outputs.md) for one run or for the demo, all or nothing.

The results folder (the "output set" of docs/outputs.md and of the command line's
messages; not a sensors' output set of :data:`coopdiag.models.registry.OUTPUT_SETS`) is
``results.nc``, ``metrics.json``, one PNG per figure and ``report.html``,
staged in a hidden directory beside the target and published as a whole with its
``manifest.json`` (:func:`~coopdiag.io.atomic.publish`): a failure at any point leaves the
target as it was, and an older set in the target is replaced, not mixed with the new one.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from coopdiag.io.atomic import atomic_write_bytes, atomic_write_text, publish
from coopdiag.io.metrics import DEMO_RUNS, demo_metrics, validate_metrics, write_metrics
from coopdiag.io.results import write_results
from coopdiag.io.scenario_file import scenario_to_toml
from coopdiag.report.figures import faulty_robot, figure_set, render_png
from coopdiag.report.html import render_report
from coopdiag.report.targets import PAPER_TARGETS, Target, targets_for_run
from coopdiag.simulation.limits import alarm_persistence
from coopdiag.simulation.result import SimulationResult
from coopdiag.simulation.scenario import Scenario
from coopdiag.simulation.stream import STREAMED_FILES

__all__ = ["DEMO_OUTPUT_FILES", "LEGACY_OUTPUT_FILES", "RUN_OUTPUT_FILES", "STREAM_OUTPUT_FILES",
           "OutputSet",
           "run_targets", "run_warnings", "write_outputs"]

_SET_FILES = ("results.nc", "metrics.json", "report.html")
#: Exact file names of a ``run`` output set (figures of :func:`figure_set` for one run).
RUN_OUTPUT_FILES: tuple[str, ...] = (*_SET_FILES, *(f"{n}.png" for n in (
    "distances", "trajectories", "localization_error", "tracking", "residuals",
    "fault_estimates")))
#: Exact file names of a ``run --stream`` output set (the series as .npy files,
#: :mod:`coopdiag.simulation.stream`).
STREAM_OUTPUT_FILES: tuple[str, ...] = (*STREAMED_FILES, "metrics.json", "scenario.toml")
#: Exact file names of a ``demo`` output set.
DEMO_OUTPUT_FILES: tuple[str, ...] = (*_SET_FILES, *(f"{n}.png" for n in (
    "distances", "trajectories", "localization_error", "tracking_nominal",
    "tracking_faulty", "tracking_ftc", "tracking_error", "residuals",
    "fault_estimates_nominal", "fault_estimates_faulty")))
#: The files a set written before manifests existed may hold (replaced without asking):
#: exactly the names of a run's or the demo's set, regular files at top level.
LEGACY_OUTPUT_FILES: tuple[str, ...] = tuple(dict.fromkeys(RUN_OUTPUT_FILES
                                                           + DEMO_OUTPUT_FILES))


@dataclass(frozen=True)
class OutputSet:
    """What :func:`write_outputs` wrote.

    Parameters
    ----------
    directory : pathlib.Path
        The output directory.
    files : tuple of str
        File names written, relative to ``directory``.
    metrics : dict
        The ``metrics.json`` content.
    targets : tuple of Target
        The paper's targets the report checked (for the main run).
    """

    directory: Path
    files: tuple[str, ...]
    metrics: dict[str, Any]
    targets: tuple[Target, ...]


def run_warnings(metrics: Mapping[str, Any], label: str = "") -> list[str]:
    """The warnings of an output set, one line each, as the report and the CLI show them.

    Parameters
    ----------
    metrics : mapping
        ``metrics.json`` content (its ``warnings`` list).
    label : str
        Prefix of a single run's warnings (``"run"`` if empty); the demo's warnings
        already name their run and are returned as they are.

    Returns
    -------
    list of str
    """
    warnings = [str(w) for w in metrics.get("warnings") or []]
    if "nominal" in metrics:  # the demo: already prefixed with their run
        return warnings
    return [f"{label or 'run'}: {w}" for w in warnings]


def is_paper_scenario(scenario: Scenario) -> bool:
    """Whether ``scenario`` is the paper's: the scenario the paper's numeric targets were
    set for.

    Its seed, storage (``store_every``) and fault-tolerant control aside (any noise
    realization, a subset of the same samples, the demo's FTC run); its duration and its
    faults not: the bounds (detection within 0.5 s, settling within 4 s, residual size and
    position error over the run) were set for the paper's fault (5 N·m on actuator 0 from
    40 s) in its 100 s run. A shortened run, another onset or size, or another fault gets
    the bounds as information (docs/outputs.md). No faults at all (the paper's nominal
    run) is the paper's scenario.
    """
    paper = Scenario.paper()
    aside: Any = {"simulation": {"seed", "store_every"}, "faults": True,
                  "control": {"fault_tolerant"}}
    faults = scenario.model_dump()["faults"]
    return bool(scenario.model_dump(exclude=aside) == paper.model_dump(exclude=aside)
                and faults in ([], paper.model_dump()["faults"]))



def run_targets(
    result: SimulationResult, demo: bool = True, label: str = "this run"
) -> tuple[Target, ...]:
    """The paper's targets that apply to a run.

    Parameters
    ----------
    result : SimulationResult
        The (faulty) run.
    demo : bool
        The demo's faulty run (its metrics combine the demo's three runs): the paper's
        targets. Otherwise only those that apply to this one run
        (:func:`~coopdiag.report.targets.targets_for_run`: no fault targets without a
        fault, one row set per fault, no tracking target without fault-tolerant control).
    label : str
        The run's label (non-demo).

    Returns
    -------
    tuple of Target
        For the demo :data:`~coopdiag.report.targets.PAPER_TARGETS`, where
        ``isolated_actuator`` expects the actuator of the run's largest injected fault (0
        for the paper scenario).
    """
    import numpy as np

    if not demo:
        scn = result.scenario
        return targets_for_run(scn.faults, bool(scn.control.fault_tolerant), label,
                               paper_scenario=is_paper_scenario(scn),
                               duration=scn.simulation.duration,
                               persistence=alarm_persistence(scn))
    k = faulty_robot(result)
    if k is None:
        return PAPER_TARGETS
    f = np.abs(np.asarray(result.fault, dtype=float)[:, k, :]).max(axis=0)
    act = int(np.argmax(f))
    return tuple(
        Target(t.key, f"isolated to actuator {act}", t.op, act, t.source)
        if t.key == "isolated_actuator"
        else t
        for t in PAPER_TARGETS
    )


def write_outputs(
    out: str | os.PathLike[str],
    runs: Mapping[str, SimulationResult],
    *,
    title: str,
    version: str,
    dpi: int = 110,
    on_file: Callable[[str], None] | None = None,
    command: Sequence[str] = ("coopdiag",),
) -> OutputSet:
    """Write ``results.nc``, ``metrics.json``, the figures and ``report.html`` into ``out``.

    Parameters
    ----------
    out : path-like
        Output directory (created if missing; existing files of the same names replaced).
    runs : mapping of str to SimulationResult
        One run (any label), or the demo's three runs ``nominal``, ``faulty``,
        ``faulty_ftc``. For the demo, ``results.nc`` holds the faulty run at its root and
        the others as groups ``nominal`` and ``faulty_ftc``, and ``metrics.json`` follows
        the key provenance of docs/outputs.md.
    title : str
        Report title.
    version : str
        coopdiag version (shown in the report).
    dpi : int
        Figure resolution.
    on_file : callable, optional
        Called with each file name once it is staged (for progress display).
    command : sequence of str
        The command line, recorded in ``manifest.json``.

    Returns
    -------
    OutputSet
        The directory, the files written and the metrics.

    Raises
    ------
    ValueError
        If ``runs`` is empty or a run's metrics do not have the docs/outputs.md layout.
    NotADirectoryError
        If ``out`` exists and is not a directory.
    IntegrityError
        If ``out`` holds files that are not part of an output set.
    """
    if not runs:
        raise ValueError("runs: expected at least one run, received none")
    demo = all(k in runs for k in DEMO_RUNS)
    if demo:
        metrics = demo_metrics(*(runs[k].metrics() for k in DEMO_RUNS))
        main = runs["faulty"]
        root = "faulty"
    else:
        root = next(iter(runs))
        main = runs[root]
        metrics = validate_metrics(main.metrics())
    targets = run_targets(main, demo=demo, label="this run")
    specs = figure_set(runs)
    files: list[str] = []

    def staged(name: str) -> None:
        files.append(name)
        if on_file is not None:
            on_file(name)

    notes = list(run_warnings(metrics, "" if demo else root))
    if demo:
        notes.insert(
            0,
            "The scenario below is the faulty run's. The nominal run is the same scenario "
            "without its [[faults]]; the fault-tolerant run (faulty_ftc) sets "
            "control.fault_tolerant = true. All three use the same seed.",
        )
    def stage(path: Callable[[str], Path]) -> None:
        write_results(runs if demo else {root: main}, path("results.nc"), root=root)
        staged("results.nc")
        write_metrics(metrics, path("metrics.json"))
        staged("metrics.json")
        figs: list[tuple[str, str, str, bytes]] = []
        for spec in specs:
            png = render_png(spec, dpi=dpi)
            atomic_write_bytes(path(f"{spec.name}.png"), png)
            figs.append((spec.name, spec.title, spec.caption, png))
            staged(f"{spec.name}.png")
        page = render_report(
            title=title,
            metrics=metrics,
            figures=figs,
            scenario_toml=scenario_to_toml(main.scenario),
            seed=int(main.seed),
            version=version,
            wall_times={k: float(r.wall_time_s) for k, r in runs.items()},
            targets=targets,
            notes=notes,
        )
        atomic_write_text(path("report.html"), page)
        staged("report.html")

    publish(out, stage, command=command, version=version,
            replaceable=DEMO_OUTPUT_FILES if demo else RUN_OUTPUT_FILES)
    files.append("manifest.json")
    return OutputSet(Path(out), tuple(files), metrics, targets)
