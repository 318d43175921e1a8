"""Simulate scenarios and write their output set: ``coopdiag demo`` / ``run`` / ``run --stream``.

:func:`run_and_write` simulates one run or the demo's three and writes the results folder
(:func:`coopdiag.report.output.write_outputs`, optionally a rosbag2 recording beside it);
:func:`run_streamed` streams one run's series to disk as ``.npy`` files with
``metrics.json`` and ``scenario.toml``, published as a whole. Both report their progress and
warnings through callbacks and return what they wrote; they print nothing (the command line
prints, docs/architecture.md).

The report layer is imported inside the functions: ``import coopdiag`` stays free of
matplotlib.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from coopdiag._validation import check_seed
from coopdiag._version import __version__
from coopdiag.simulation.result import SimulationResult
from coopdiag.simulation.scenario import Scenario
from coopdiag.simulation.stream import StreamTarget
from coopdiag.workflows._checks import check_out, check_record, check_runs, check_scenario

if TYPE_CHECKING:
    from coopdiag.report.targets import Target

__all__ = ["RunOutputs", "StreamedRun", "demo_runs", "run_and_write", "run_streamed"]


def demo_runs() -> tuple[dict[str, Scenario], int]:
    """The demo's three runs of the paper scenario (``coopdiag demo``) and their seed.

    ``"nominal"`` (no fault), ``"faulty"`` (the paper's fault, no fault-tolerant control)
    and ``"faulty_ftc"`` (the fault with fault-tolerant control), for
    :func:`run_and_write`.
    """
    paper = Scenario.paper()
    faulty = paper.with_overrides({"control.fault_tolerant": False})
    runs = {
        "nominal": faulty.nominal(),
        "faulty": faulty,
        "faulty_ftc": faulty.with_overrides({"control.fault_tolerant": True}),
    }
    return runs, paper.simulation.seed

#: ``progress(description, fraction)``: what is being done and how far (0..1).
Progress = Callable[[str, float], None]
#: ``warn(lines)``: warnings to show now, one line each.
Warn = Callable[[Sequence[str]], None]


@dataclass(frozen=True)
class RunOutputs:
    """What :func:`run_and_write` simulated and wrote.

    Attributes
    ----------
    directory : pathlib.Path
        The output directory.
    files : tuple of str
        The files written into it (``manifest.json`` last).
    metrics : dict
        The ``metrics.json`` content.
    targets : tuple of Target
        The paper's targets the report checked.
    results : mapping of str to SimulationResult
        The runs, by label (``""`` for ``coopdiag run``).
    record : pathlib.Path or None
        The rosbag2 recording written beside the set, if asked.
    warnings : tuple of str
        The report's warnings, one line each (:func:`coopdiag.report.output.run_warnings`).
    """

    directory: Path
    files: tuple[str, ...]
    metrics: dict[str, Any]
    targets: tuple[Target, ...]
    results: Mapping[str, SimulationResult]
    record: Path | None
    warnings: tuple[str, ...]


@dataclass(frozen=True)
class StreamedRun:
    """What :func:`run_streamed` wrote.

    Attributes
    ----------
    directory : pathlib.Path
        The output directory.
    files : tuple of str
        Its files, sorted.
    size_bytes : int
        Their total size.
    metrics : dict
        The ``metrics.json`` content.
    result : SimulationResult
        The run (its series are memory maps of the ``.npy`` files).
    divergences : tuple of str
        The run's divergence note, if it diverged (``"diverged at t = ..."``).
    warnings : tuple of str
        The report's warnings, one line each (:func:`coopdiag.report.output.run_warnings`).
    """

    directory: Path
    files: tuple[str, ...]
    size_bytes: int
    metrics: dict[str, Any]
    result: SimulationResult
    divergences: tuple[str, ...]
    warnings: tuple[str, ...]


def _simulate(
    scenario: Scenario, seed: int, progress: Callable[[float], None] | None,
    stream: StreamTarget | None = None,
) -> SimulationResult:
    """One run with ``progress(fraction)`` (None: no progress reported)."""
    from coopdiag.simulation.engine import simulate

    if progress is None:
        return simulate(scenario, seed=seed, stream=stream)

    def steps(done: int, total: int) -> None:
        progress(done / total if total else 1.0)

    return simulate(scenario, seed=seed, progress=steps, stream=stream)


def _divergences(result: SimulationResult) -> list[str]:
    return [n for n in result.notes if n.startswith("diverged at")]


def run_and_write(
    runs: Mapping[str, Scenario],
    seed: int,
    out: str | os.PathLike[str],
    *,
    title: str | None = None,
    version: str = __version__,
    command: Sequence[str] = ("coopdiag",),
    record: str | os.PathLike[str] | None = None,
    progress: Progress | None = None,
    warn: Warn | None = None,
) -> RunOutputs:
    """Simulate ``runs`` with ``seed`` and write their output set into ``out``.

    Parameters
    ----------
    runs : mapping of str to Scenario
        One run (label ``""``) or the demo's three (``nominal``, ``faulty``,
        ``faulty_ftc``; :func:`coopdiag.report.output.write_outputs`).
    seed : int
        Seed of every run.
    out : path-like
        Output directory, published as a whole (nothing changes there on a failure).
        Checked before any run: not a file, writable, and holding nothing but a coopdiag
        output set.
    title : str, optional
        The report's title; default ``"coopdiag run: <out's name>"`` (``"coopdiag demo:
        ..."`` for the demo's three runs).
    version : str
        The coopdiag version the report and the manifest name; default this package's.
    command : sequence of str
        The command line, recorded in ``manifest.json``.
    record : path-like, optional
        Also record the run labelled ``""`` as a rosbag2 folder there
        (:func:`coopdiag.io.logs.bag_writer.write_recording`): a new folder, checked
        with ``out`` before any run.
    progress : callable, optional
        ``progress(description, fraction)``; None: the simulations report no progress.
    warn : callable, optional
        Called with a run's divergence note (``"<label>: diverged at ..."``) as soon as
        that run ends, before the set is written.

    Returns
    -------
    RunOutputs

    Raises
    ------
    ArgumentError
        Before any run: ``runs`` is not a non-empty mapping of labels to Scenarios, ``seed``
        is not an integer in ``0..2**64-1``, ``out`` is a file or not writable, ``record``
        exists or there is no run labelled ``""`` to record.
    IntegrityError
        Before any run: ``out`` holds files coopdiag did not write.
    """
    from coopdiag.io.metrics import DEMO_RUNS
    from coopdiag.report.output import (
        DEMO_OUTPUT_FILES,
        RUN_OUTPUT_FILES,
        run_warnings,
        write_outputs,
    )

    runs = check_runs(runs)
    check_seed(seed)
    demo = all(k in runs for k in DEMO_RUNS)  # the set write_outputs writes
    check_out(out, DEMO_OUTPUT_FILES if demo else RUN_OUTPUT_FILES)
    if record is not None:
        check_record(record, runs)
    if title is None:
        title = f"coopdiag {'demo' if demo else 'run'}: {Path(out).name}"
    update: Progress = progress or (lambda _desc, _frac: None)
    results: dict[str, SimulationResult] = {}
    n = len(runs)
    for i, (label, sc) in enumerate(runs.items()):
        name = label or "run"
        update(f"simulating {name}", i / (n + 1))

        def cb(frac: float, i: int = i, name: str = name) -> None:
            update(f"simulating {name}", (i + float(frac)) / (n + 1))

        results[label] = _simulate(sc, seed, cb if progress is not None else None)
        if warn is not None:
            for note in _divergences(results[label]):
                warn([f"{name}: {note}"])
    update("writing outputs", n / (n + 1))
    written = write_outputs(out, results, title=title, version=version,
                            on_file=lambda f: update(f"writing {f}", n / (n + 1)),
                            command=list(command))
    if record is not None:
        from coopdiag.io.logs.bag_writer import write_recording

        update("recording the sensor streams", n / (n + 1))
        write_recording(record, results[""])
    update("done", 1.0)
    label = "" if len(results) > 1 else next(iter(results))
    return RunOutputs(Path(out), written.files, written.metrics, written.targets, results,
                      None if record is None else Path(record),
                      tuple(run_warnings(written.metrics, label)))


def run_streamed(
    scenario: Scenario,
    seed: int,
    out: str | os.PathLike[str],
    *,
    version: str = __version__,
    command: Sequence[str] = ("coopdiag",),
    progress: Progress | None = None,
) -> StreamedRun:
    """Simulate ``scenario`` streaming its series into ``out`` (``coopdiag run --stream``).

    The series go to ``.npy`` files in chunks (:mod:`coopdiag.simulation.stream`), with
    ``metrics.json`` and ``scenario.toml``; the folder is published as a whole with its
    ``manifest.json`` (:class:`coopdiag.io.atomic.OutputTransaction`): nothing under
    ``out`` if the run fails.

    Parameters
    ----------
    scenario : Scenario
    seed : int
    out : path-like
        Output directory, checked before the run (as :func:`run_and_write`'s).
    version : str
        The coopdiag version recorded in the manifest; default this package's.
    command : sequence of str
        The command line, recorded in ``manifest.json``.
    progress : callable, optional
        ``progress(description, fraction)``; None: the simulation reports no progress.

    Returns
    -------
    StreamedRun

    Raises
    ------
    ArgumentError, IntegrityError
        Before the run: as :func:`run_and_write`.
    """
    from coopdiag.io.atomic import OutputTransaction, atomic_write_text
    from coopdiag.io.metrics import validate_metrics, write_metrics
    from coopdiag.io.scenario_file import scenario_to_toml
    from coopdiag.report.output import STREAM_OUTPUT_FILES, run_warnings

    check_scenario(scenario)
    check_seed(seed)
    check_out(out, STREAM_OUTPUT_FILES)

    update: Progress = progress or (lambda _desc, _frac: None)
    with OutputTransaction(out, command=list(command), version=version,
                           replaceable=STREAM_OUTPUT_FILES) as tx:
        update("simulating (streamed to disk)", 0.0)

        def cb(frac: float) -> None:
            update("simulating (streamed to disk)", 0.9 * float(frac))

        res = _simulate(scenario, seed, cb if progress is not None else None, stream=tx)
        update("metrics", 0.9)
        metrics = validate_metrics(res.metrics())
        write_metrics(metrics, tx.path("metrics.json"))
        atomic_write_text(tx.path("scenario.toml"), scenario_to_toml(scenario))
        update("writing the manifest", 0.95)
    paths = list(Path(out).iterdir())
    return StreamedRun(Path(out), tuple(sorted(p.name for p in paths)),
                       sum(p.stat().st_size for p in paths), metrics, res,
                       tuple(_divergences(res)), tuple(run_warnings(metrics, "")))
