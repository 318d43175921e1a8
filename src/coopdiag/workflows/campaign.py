"""A Monte-Carlo fault campaign in its folder, resumable: ``coopdiag campaign``.

:func:`open_campaign` draws the runs (:func:`coopdiag.simulation.montecarlo.sample_runs`),
opens the campaign folder under its lock (:class:`coopdiag.io.campaign_store.CampaignStore`:
identity, quarantine of damaged files, the runs already done) and returns a
:class:`Campaign`; :meth:`Campaign.run` executes the missing runs on Dask
(:func:`coopdiag.simulation.montecarlo.run_campaign`), storing each row as it arrives, then
summarizes them (:mod:`coopdiag.diagnosis.campaign_stats`), draws ``roc.png`` and writes
``runs.parquet`` and ``summary.json``. Progress and status go to callbacks; nothing is
printed here (the command line prints, docs/architecture.md)::

    with open_campaign(scenario, "out/c", CampaignOptions(runs=100)) as campaign:
        print(campaign.n_done, "done,", campaign.n_missing, "to run")
        report = campaign.run(progress=lambda p: print(p.done, p.total, p.eta))

Option checks name the fields (``CampaignOptions.runs``, ``FaultSampling.kinds``), as the
other options objects do; the command line maps them to its flags (``--runs``).
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path
from types import TracebackType
from typing import Any

from coopdiag._validation import check_flag, check_int, check_number, check_seed
from coopdiag.diagnosis.campaign_stats import (
    CampaignROC,
    CampaignSummary,
    campaign_roc,
    row_problem,
    summarize_campaign,
)
from coopdiag.errors import (
    ArgumentError,
    CampaignFailedError,
    CampaignInterrupted,
    is_input_error,
)
from coopdiag.io.campaign_store import CampaignStore, campaign_identity
from coopdiag.io.scenario_file import scenario_to_toml
from coopdiag.simulation import montecarlo
from coopdiag.simulation.inspection import shared_actuators
from coopdiag.simulation.montecarlo import FaultSampling, RunSpec
from coopdiag.simulation.scenario import Scenario
from coopdiag.workflows._checks import check_out, check_scenario

__all__ = [
    "MAX_CONNECT_TIMEOUT",
    "MAX_RUNS",
    "Campaign",
    "CampaignOptions",
    "CampaignProgress",
    "CampaignReport",
    "campaign_eta",
    "open_campaign",
]

#: Default limit of the runs of one campaign (``--max-runs``).
MAX_RUNS = 100_000
#: Longest --connect-timeout (s): an hour; inf or huge values overflow the socket timeout.
MAX_CONNECT_TIMEOUT = 3600.0


@dataclass(frozen=True)
class CampaignOptions:
    """How a campaign runs: the options of ``coopdiag campaign``, checked at construction.

    Parameters
    ----------
    runs : int
        Number of runs (``--runs``, >= 1 and at most ``max_runs``).
    seed : int
        Campaign seed (``--seed``, in ``0..2**64-1``); run ``i`` draws from
        ``SeedSequence([seed, i])``.
    scheduler : str, optional
        Address of a running Dask scheduler (``--scheduler``, checked by
        :func:`coopdiag.simulation.montecarlo.check_scheduler`); None: a LocalCluster.
    insecure : bool
        Allow plain ``tcp://`` to another host (``--insecure``).
    connect_timeout : float
        Seconds to wait for the scheduler (``--connect-timeout``, in (0, 3600]).
    workers : int
        Worker processes of the LocalCluster (``--workers``, >= 1 without a scheduler).
    max_runs : int
        Refuse more runs (``--max-runs``).

    Raises
    ------
    ArgumentError
        The first bad option, named by its field (``CampaignOptions.runs: expected an
        integer >= 1, received 0``; ``coopdiag campaign`` shows its flag instead).
    SchedulerError
        A malformed or insecure scheduler address.
    """

    runs: int
    seed: int = 0
    scheduler: str | None = None
    insecure: bool = False
    connect_timeout: float = 5.0
    workers: int = 2
    max_runs: int = MAX_RUNS

    def __post_init__(self) -> None:
        runs = check_int(self.runs, "CampaignOptions.runs", low=1)
        max_runs = check_int(self.max_runs, "CampaignOptions.max_runs", low=1)
        if runs > max_runs:
            raise ArgumentError(f"CampaignOptions.runs: {runs:,} is more than the limit of "
                                f"{max_runs:,} runs (CampaignOptions.max_runs); raise "
                                "CampaignOptions.max_runs to allow it")
        check_seed(self.seed, "CampaignOptions.seed")
        check_number(self.connect_timeout, "CampaignOptions.connect_timeout", low=0.0,
                     high=MAX_CONNECT_TIMEOUT, low_open=True)  # also refuses nan and inf
        check_int(self.workers, "CampaignOptions.workers",
                  low=1 if self.scheduler is None else None)
        check_flag(self.insecure, "CampaignOptions.insecure")
        if self.scheduler is not None:
            montecarlo.check_scheduler(self.scheduler, insecure=self.insecure)

    @property
    def parallel(self) -> int:
        """Runs at once, as the ETA counts them: the local workers, 1 on a scheduler."""
        return self.workers if self.scheduler is None else 1


def campaign_eta(run_times: Sequence[float], remaining: int, parallel: int) -> str:
    """``"ETA 12 s"`` from the measured times of completed runs, ``"ETA unknown"`` before.

    Only completed runs' own wall times count (``wall_time_s`` of their rows), not the
    time spent starting workers or designing observers, which would inflate an ETA taken
    from the elapsed time; ``parallel`` runs go at once.
    """
    times = [t for t in run_times if t == t and t >= 0.0]
    if not times:
        return "ETA unknown"
    eta = sum(times) / len(times) * remaining / max(1, min(parallel, max(remaining, 1)))
    return f"ETA {eta:.0f} s"


@dataclass(frozen=True)
class CampaignProgress:
    """Where a running campaign is, after each finished run.

    Attributes
    ----------
    done, total : int
        Runs finished by this call, of the runs it executes.
    elapsed_s : float
        Seconds since :meth:`Campaign.run` started.
    eta : str
        :func:`campaign_eta` of the runs left.
    """

    done: int
    total: int
    elapsed_s: float
    eta: str


@dataclass(frozen=True)
class CampaignReport:
    """The outcome of :meth:`Campaign.run`.

    Attributes
    ----------
    folder : pathlib.Path
        The campaign folder (``runs.parquet``, ``summary.json``, ``roc.png``, ``runs/``).
    summary : CampaignSummary
        Rates and means with 95 % confidence intervals.
    roc : CampaignROC or None
        The residual test's ROC (None without faulty and fault-free runs to compare).
    executed : int
        Runs executed by this call (the others were done before).
    wall_s : float
        Seconds the call took.
    """

    folder: Path
    summary: CampaignSummary
    roc: CampaignROC | None
    executed: int
    wall_s: float


@dataclass
class Campaign:
    """An open campaign folder, under its lock until :meth:`close` (or the ``with`` block).

    Attributes
    ----------
    scenario : Scenario
        The base scenario of every run.
    folder : pathlib.Path
    options : CampaignOptions
    specs : list of RunSpec
        Every run of the campaign.
    store : CampaignStore
    fresh : bool
        The folder did not exist before: a failure before any run removes it.
    """

    scenario: Scenario
    folder: Path
    options: CampaignOptions
    specs: list[RunSpec]
    store: CampaignStore
    fresh: bool
    _run_times: list[float] = field(default_factory=list, repr=False)

    @property
    def quarantined(self) -> tuple[str, ...]:
        """``"<file>: <reason>"`` for each damaged file moved to ``quarantine/`` on opening."""
        return tuple(self.store.quarantined)

    @property
    def n_done(self) -> int:
        """Runs of this campaign already stored."""
        return self.options.runs - self.n_missing

    @property
    def n_missing(self) -> int:
        """Runs still to execute."""
        done = self.store.done()
        return sum(1 for s in self.specs if s.run_id not in done)

    def close(self) -> None:
        """Release the folder's lock."""
        self.store.close()

    def __enter__(self) -> Campaign:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def _on_row(self, row: Mapping[str, Any]) -> None:
        self.store.write_row(row)
        if isinstance(row.get("wall_time_s"), (int, float)):
            self._run_times.append(float(row["wall_time_s"]))

    def run(self, *, status: Callable[[str], None] | None = None,
            progress: Callable[[CampaignProgress], None] | None = None) -> CampaignReport:
        """Execute the missing runs, then write the summary, the table and ``roc.png``.

        Parameters
        ----------
        status : callable, optional
            Called with a short text at each stage before the first row (starting
            workers, connecting, designing observers).
        progress : callable, optional
            Called with a :class:`CampaignProgress` after each finished run.

        Returns
        -------
        CampaignReport

        Raises
        ------
        CampaignFailedError
            Every run of the campaign failed (the message gives the first run's error); a
            fresh folder is then removed.
        CampaignInterrupted
            On Ctrl-C: the runs finished so far are stored; the same call resumes.
        SchedulerError
            The scheduler does not answer (a fresh folder is then removed).
        """
        from coopdiag.io.atomic import atomic_write_bytes
        from coopdiag.report.campaign import roc_figure
        from coopdiag.report.figures import render_png

        t0 = time.perf_counter()
        opts = self.options

        def tick(k: int, n: int) -> None:
            if progress is not None:
                progress(CampaignProgress(k, n, time.perf_counter() - t0,
                                          campaign_eta(self._run_times, n - k, opts.parallel)))

        try:
            executed = montecarlo.run_campaign(
                partial(montecarlo.campaign_run, self.scenario), self.specs,
                done=self.store.done(), on_row=self._on_row, scheduler=opts.scheduler,
                n_workers=opts.workers, progress=tick, connect_timeout=opts.connect_timeout,
                status=status)
        except KeyboardInterrupt:
            saved = len(self.store.done() & {s.run_id for s in self.specs})
            raise CampaignInterrupted(
                f"interrupted; {saved} of {opts.runs} runs saved in {self.folder}; run the "
                "same command to resume", saved=saved, total=opts.runs,
                folder=str(self.folder)) from None
        except Exception as exc:  # e.g. the scheduler does not answer: leave nothing
            if self.fresh and not self.store.done() and is_input_error(exc):
                self.store.close()
                shutil.rmtree(self.folder, ignore_errors=True)
            raise
        rows = self.store.rows(opts.runs)
        failed = [r for r in rows if r.get("error")]
        if rows and len(failed) == len(rows):  # nothing to summarize: an error, not a report
            first = min(failed, key=lambda r: int(r["run_id"]))
            if self.fresh:
                self.store.close()
                shutil.rmtree(self.folder, ignore_errors=True)
                kept = "nothing was kept"
            else:
                kept = (f"their rows are in {self.folder}/runs/ (remove the folder to run "
                        "them again)")
            raise CampaignFailedError(
                f"every run of the campaign failed ({len(rows)} of {opts.runs}); {kept}. "
                f"Run {first['run_id']}: {first['error']}")
        summary = summarize_campaign(rows)
        roc = campaign_roc(rows)
        record: dict[str, Any] = {"summary": summary.as_dict(),
                                  "roc": None if roc is None else roc.as_dict()}
        if roc is not None:
            atomic_write_bytes(self.folder / "roc.png", render_png(roc_figure(roc)))
        self.store.consolidate(opts.runs, record)
        return CampaignReport(self.folder, summary, roc, int(executed),
                              time.perf_counter() - t0)


def open_campaign(
    scenario: Scenario,
    folder: str | os.PathLike[str],
    options: CampaignOptions,
    sampling: FaultSampling | None = None,
) -> Campaign:
    """Draw the runs of a campaign and open its folder (created if missing) under its lock.

    Parameters
    ----------
    scenario : Scenario
        The base of every run (its own faults are replaced by each run's).
    folder : path-like
        The campaign folder: new, empty, or holding this same campaign (resumed).
    options : CampaignOptions
    sampling : FaultSampling, optional
        How each run's fault is drawn; default ``FaultSampling()``.

    Returns
    -------
    Campaign
        Close it (or use it in a ``with`` block) to release the lock.

    Raises
    ------
    ArgumentError
        ``scenario``, ``options`` or ``sampling`` of the wrong class, or ``folder`` a file
        or not writable.
    ScenarioError
        The folder holds another campaign (other scenario, seed or sampling).
    IntegrityError
        The folder holds files of another command or of the user, and no campaign.
    IntegrityError
        Its ``campaign.json`` is not a campaign identity.
    FolderLockedError
        Another live process runs a campaign there.
    """
    check_scenario(scenario)
    if not isinstance(options, CampaignOptions):
        raise ArgumentError(f"options: expected a CampaignOptions, received "
                            f"{type(options).__name__}")
    s = FaultSampling() if sampling is None else sampling
    if not isinstance(s, FaultSampling):
        raise ArgumentError(f"sampling: expected a FaultSampling, received {type(s).__name__}")
    path = check_out(folder, resume_marker="campaign.json", name="folder")
    specs = montecarlo.sample_runs(options.runs, n_robots=scenario.n_robots,
                                   n_actuators=shared_actuators(scenario),
                                   duration=scenario.simulation.duration, sampling=s,
                                   seed=options.seed)
    identity = campaign_identity(scenario_to_toml(scenario), options.seed, asdict(s))
    fresh = not path.exists()  # then a failure before any run removes what we created
    store = CampaignStore(path, identity, lock=True, check_row=row_problem)
    return Campaign(scenario, path, options, specs, store, fresh)

