"""The commands' workflows as library functions (docs/architecture.md, "Workflows").

Each function composes the layers below it into what one command of the command line does
(read the input, run, write the output set) and returns what it did; progress, status and
warnings go to callbacks. The command line (:mod:`coopdiag.cli`) only parses its
arguments, calls these and prints. The report layer (matplotlib) is imported inside the
functions, so ``import coopdiag`` stays light.

| function | command |
|---|---|
| :func:`analyze_scenario` | ``analyze`` |
| :func:`load_scenario` | the scenario argument of ``run``, ``analyze``, ``campaign``, ``live`` |
| :func:`run_and_write` | ``demo``, ``run`` |
| :func:`run_streamed` | ``run --stream`` |
| :func:`open_campaign`, :meth:`Campaign.run` | ``campaign`` |
| :func:`diagnose_recording` | ``diagnose`` |
"""

from coopdiag.simulation.montecarlo import FaultSampling  # open_campaign's sampling argument
from coopdiag.workflows.analyze import ScenarioAnalysis, analyze_scenario
from coopdiag.workflows.campaign import (
    Campaign,
    CampaignOptions,
    CampaignProgress,
    CampaignReport,
    campaign_eta,
    open_campaign,
)
from coopdiag.workflows.diagnose import DiagnosedLog, diagnose_recording
from coopdiag.workflows.inputs import load_scenario
from coopdiag.workflows.run import (
    RunOutputs,
    StreamedRun,
    demo_runs,
    run_and_write,
    run_streamed,
)

__all__ = [
    "Campaign",
    "CampaignOptions",
    "CampaignProgress",
    "CampaignReport",
    "DiagnosedLog",
    "FaultSampling",
    "RunOutputs",
    "ScenarioAnalysis",
    "StreamedRun",
    "analyze_scenario",
    "campaign_eta",
    "demo_runs",
    "diagnose_recording",
    "load_scenario",
    "open_campaign",
    "run_and_write",
    "run_streamed",
]
