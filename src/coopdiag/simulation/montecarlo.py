"""Monte-Carlo fault campaigns: sampled runs, executed on Dask distributed.

A campaign is a list of :class:`RunSpec` (seed and sampled fault of each run) drawn by
:func:`sample_runs` (``_mc_sampling.py``), executed by :func:`run_campaign` on a Dask
cluster (``_mc_dask.py``: a ``LocalCluster`` by default, or a running scheduler given by
address), each run computed by :func:`campaign_run` (here). Storage is the caller's:
``run_campaign`` skips the run ids it is told are done and hands each finished row to a
callback, so an interrupted campaign resumes where it stopped (see
:mod:`coopdiag.io.campaign_store`; the whole workflow with its folder:
:mod:`coopdiag.workflows.campaign`).

Run ``i`` of a campaign with seed ``s`` draws from ``SeedSequence([s, i])``, so a run's
fault and noise do not depend on how many runs the campaign has: growing a campaign from
100 to 1000 runs keeps the first 100.

Security: Dask's channel between client, scheduler and workers carries *pickles*, i.e.
code the other side executes. A plain ``tcp://`` scheduler on another machine therefore
lets anyone on the network path read the runs and run code in this process and on the
workers. :func:`check_scheduler` accepts plain ``tcp://`` only to a loopback address
unless told ``insecure=True``; ``tls://`` uses Dask's security configuration
(``distributed.comm.tls.*``: CA file, client certificate and key). The local cluster
serves no HTTP pages (no dashboard and no HTTP routes: its listeners, on loopback, answer 404).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from coopdiag.diagnosis.metrics import fault_free_mask
from coopdiag.errors import ScenarioError
from coopdiag.simulation._mc_dask import (
    _safe_call,  # noqa: F401 (the in-process executors of tests)
    check_scheduler,
    run_campaign,
)
from coopdiag.simulation._mc_sampling import FaultSampling, RunSpec, sample_runs
from coopdiag.simulation.engine import simulate
from coopdiag.simulation.scenario import Scenario

__all__ = [
    "FaultSampling",
    "RunSpec",
    "campaign_run",
    "check_scheduler",
    "run_campaign",
    "sample_runs",
]


def campaign_run(
    scenario: Scenario, spec: RunSpec, *, detection_window: float = 1.0
) -> dict[str, Any]:
    """Simulate one run of a campaign and return its row (metrics and residual peaks).

    The scenario's own faults are replaced by the spec's (none for a fault-free run).

    Parameters
    ----------
    scenario : Scenario
        The campaign's base scenario.
    spec : RunSpec
        The run: seed and sampled fault.
    detection_window : float
        Length (s) of the window after onset over which the faulty residual peak (for the
        ROC curve) is taken.

    Returns
    -------
    dict
        The top-level metrics of docs/outputs.md (JSON scalars), ``faulty``, ``fault_magnitude``,
        ``identified_magnitude``, ``residual_peak_fault_free`` (max residual over all
        robots' fault-free time) and ``residual_peak_fault`` (max residual of the faulty
        robot over ``[onset, onset + detection_window]``; None for a fault-free run),
        ``threshold`` (max over robots) and ``wall_time_s``.
    """
    faults: list[dict[str, Any]] = []
    if spec.faulty:
        faults.append(
            {
                "robot": spec.robot,
                "actuator": spec.actuator,
                "kind": spec.kind,
                "magnitude": spec.magnitude,
                "start": spec.onset,
            }
        )
    try:
        sc = scenario.with_overrides({"faults": faults})
    except ScenarioError as exc:  # name the campaign, not the overrides the user never wrote
        raise ScenarioError(
            f"campaign scenario with run {spec.run_id}'s fault"
            f"{str(exc).removeprefix('overrides')}\n(in the process that ran it: a fault "
            "or robot kind registered at run time is known to campaign workers only if a "
            "module they import registers it, docs/architecture.md \"Where to add\")"
        ) from None
    result = simulate(sc, seed=spec.seed)
    metrics = result.metrics()
    # the scalars only: the lists (faults, warnings) stay in the runs' own metrics
    row: dict[str, Any] = {k: v for k, v in metrics.items()
                           if k not in ("per_robot", "faults", "warnings")}
    t = result.time
    dcfg = sc.diagnosis
    free = fault_free_mask(t, result.fault_windows(), dcfg.startup, dcfg.recovery_time)
    res = result.residual
    row["residual_peak_fault_free"] = float(np.max(res[free])) if free.any() else None
    row["residual_peak_fault"] = None
    if spec.faulty:
        win = (t >= spec.onset) & (t <= spec.onset + detection_window)
        if win.any():
            row["residual_peak_fault"] = float(np.max(res[win, spec.robot]))
    row["faulty"] = spec.faulty
    row["fault_magnitude"] = spec.magnitude
    row["identified_magnitude"] = metrics.get("identified_fault_size")
    row["threshold"] = float(np.max(result.threshold))
    row["wall_time_s"] = float(result.wall_time_s)
    return row
