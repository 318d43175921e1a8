"""``coopdiag campaign``: parse, call :mod:`coopdiag.workflows.campaign`, print."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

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
    check_limits,
)
from coopdiag._cli_guards import default_out as _default_out
from coopdiag.cli._app import check_out, console, heading, is_tty, load_scenario, progress_bar
from coopdiag.cli._app import warn as _warn
from coopdiag.errors import ArgumentError, CampaignInterrupted

if TYPE_CHECKING:
    from coopdiag.diagnosis.campaign_stats import CampaignSummary
    from coopdiag.workflows.campaign import CampaignProgress

__all__ = ["campaign"]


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


#: The options objects' fields as ``campaign``'s flags set them (the library names the
#: fields, the command line its flags).
_FLAGS = {"FaultSampling.fault_free_share": "--fault-free-share",
          "FaultSampling.magnitude": "--min-magnitude / --max-magnitude",
          "FaultSampling.kinds": "--fault-kinds",
          "CampaignOptions.max_runs": "--max-runs",
          "CampaignOptions.runs": "--runs",
          "CampaignOptions.seed": "--seed",
          "CampaignOptions.connect_timeout": "--connect-timeout",
          "CampaignOptions.workers": "--workers",
          "CampaignOptions.insecure": "--insecure"}


def _as_flags(message: str) -> str:
    for field, flag in _FLAGS.items():
        message = message.replace(field, flag)
    return message


def _kinds_help() -> str:
    """``--fault-kinds``' help: the kinds of the fault-kind registry when the help is built."""
    from coopdiag.diagnosis.fault_kinds import fault_kind_names
    from coopdiag.models.registry import choices_text

    return ("Comma-separated fault kinds to sample from uniformly (kinds of the fault-kind "
            f"registry: {choices_text(fault_kind_names())}).")


def _print_campaign(con: Console, summary: CampaignSummary, out: Path, wall: float) -> None:
    heading(con, "Campaign summary (95 % confidence intervals)")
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
    con.print(table)
    con.print(f"runs: {summary.n_runs} ({summary.n_faulty} faulty, {summary.n_fault_free} "
              f"fault-free, {summary.n_failed} failed); took {wall:.1f} s")
    con.print(escape(f"wrote {out}/runs.parquet, summary.json, roc.png, runs/"))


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
        "--fault-kinds", help=_kinds_help())] = "abrupt",  # evaluated as --help is built
) -> int:
    """Run a Monte-Carlo fault campaign on Dask; resumable (re-run to finish what is missing).

    Each run draws its seed and fault (robot, actuator, size, onset) from the campaign seed;
    its metrics become one row of runs.parquet. summary.json holds the detection rate,
    false-alarm rate, detection delay and estimation error with 95 % confidence intervals
    and the ROC curve of the residual test; roc.png plots it.
    """
    from coopdiag.simulation.montecarlo import FaultSampling
    from coopdiag.workflows.campaign import CampaignOptions, open_campaign

    try:
        options = CampaignOptions(runs=runs, seed=seed, scheduler=scheduler,
                                  insecure=insecure, connect_timeout=connect_timeout,
                                  workers=workers, max_runs=max_runs)
    except ArgumentError as exc:  # name the flags, not the dataclass fields
        raise BadInputError(_as_flags(str(exc))) from None
    sc = load_scenario(scenario)
    out_dir = out if out is not None else _default_out(scenario, "-campaign")
    check_out(out_dir, resume_marker="campaign.json")
    # on a remote cluster the workers' memory is theirs; its time is still ours to wait
    _warn(check_limits(sc.nominal(), runs=runs, workers=workers if scheduler is None else runs,
                       max_memory=max_memory if scheduler is None else "1e30",
                       max_time=max_time))
    kinds = _fault_kinds(fault_kinds)
    try:
        sampling = FaultSampling(fault_free_share=fault_free_share,
                                 magnitude=(min_magnitude, max_magnitude), kinds=kinds)
    except ArgumentError as exc:  # name the flags, not the dataclass fields
        raise BadInputError(_as_flags(str(exc))) from None
    with open_campaign(sc, out_dir, options, sampling) as camp:  # the lock: to the end
        con = console()
        if camp.quarantined:
            n_runs = sum(q.startswith("runs/") for q in camp.quarantined)
            what = [f"redoing {n_runs} run(s)"] if n_runs else []
            if any(q.startswith("campaign.json") for q in camp.quarantined):
                what.append("campaign.json written again")
            con.print(escape(
                f"quarantined {len(camp.quarantined)} damaged file(s) into {out_dir}/"
                f"quarantine/ ({' and '.join(what)}): " + "; ".join(camp.quarantined)))
        missing = camp.n_missing
        con.print(f"campaign: {runs} runs, {runs - missing} already done, {missing} to run")
        tty = is_tty()
        with progress_bar(tty and missing > 0) as update:

            def say(msg: str) -> None:
                if not tty:
                    con.print(escape(msg))
                update(msg, 0.0)

            def tick(p: CampaignProgress) -> None:
                k, n = p.done, p.total
                update(f"run {k}/{n}, {p.eta}", k / n)
                if not tty and (k == n or k % max(1, n // 10) == 0):
                    con.print(f"{k}/{n} runs done, {p.elapsed_s:.0f} s elapsed, {p.eta}")

            try:
                report = camp.run(status=say, progress=tick)
            except CampaignInterrupted as exc:
                raise InterruptedRunError(str(exc)) from None
        _print_campaign(con, report.summary, out_dir, report.wall_s)
    return 0
