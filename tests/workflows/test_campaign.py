"""The campaign workflow as a library call: options, resume, Ctrl-C, clean-up, the report."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from coopdiag.errors import (
    ArgumentError,
    CampaignFailedError,
    CampaignInterrupted,
    IntegrityError,
    SchedulerError,
)
from coopdiag.simulation import montecarlo
from coopdiag.simulation.montecarlo import FaultSampling, RunSpec, sample_runs
from coopdiag.simulation.scenario import Scenario
from coopdiag.workflows import CampaignOptions, CampaignProgress, campaign_eta, open_campaign


@pytest.fixture(scope="module")
def short() -> Scenario:
    return Scenario.paper().with_overrides({"simulation.duration": 2.0, "diagnosis.startup": 0.5})


def _in_process(stop_after: int | None = None) -> Callable[..., int]:
    """run_campaign without Dask: the real rows of ``fn`` in this process (Ctrl-C after
    ``stop_after`` rows)."""
    def run(fn: Callable[[RunSpec], Mapping[str, Any]], specs: Iterable[RunSpec], *,
            done: Iterable[int] = (), on_row: Callable[[dict[str, Any]], object],
            progress: Callable[[int, int], None] | None = None,
            status: Callable[[str], None] | None = None, **kw: Any) -> int:
        todo = [s for s in specs if s.run_id not in set(done)]
        if status is not None:
            status("in process")
        for k, s in enumerate(todo, start=1):
            if stop_after is not None and k > stop_after:
                raise KeyboardInterrupt
            on_row(montecarlo._safe_call(fn, s))
            if progress is not None:
                progress(k, len(todo))
        return len(todo)
    return run


def test_a_campaign_runs_reports_and_resumes(short: Scenario, tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "c"
    options = CampaignOptions(runs=3, seed=5)
    sampling = FaultSampling(fault_free_share=0.3, magnitude=(3.0, 6.0))
    # Ctrl-C after the first row: the message and the counts say what is saved
    monkeypatch.setattr(montecarlo, "run_campaign", _in_process(stop_after=1))
    with open_campaign(short, out, options, sampling) as camp, \
            pytest.raises(CampaignInterrupted) as info:
        assert (camp.n_done, camp.n_missing) == (0, 3)
        camp.run()
    assert (info.value.saved, info.value.total) == (1, 3)
    assert str(info.value) == (f"interrupted; 1 of 3 runs saved in {out}; run the same "
                               "command to resume")
    assert isinstance(info.value, KeyboardInterrupt)
    # resumed: only the two missing runs, with progress and status through the callbacks
    monkeypatch.setattr(montecarlo, "run_campaign", _in_process())
    seen: list[CampaignProgress] = []
    said: list[str] = []
    with open_campaign(short, out, options, sampling) as camp:
        assert (camp.n_done, camp.n_missing, camp.quarantined) == (1, 2, ())
        report = camp.run(status=said.append, progress=seen.append)
    assert said == ["in process"]
    assert [(p.done, p.total) for p in seen] == [(1, 2), (2, 2)]
    assert all(p.eta.startswith("ETA ") and p.elapsed_s >= 0 for p in seen)
    assert report.executed == 2 and report.folder == out
    # the report is what the folder holds, and the runs are the ones the seed draws
    specs = sample_runs(3, n_robots=short.n_robots, n_actuators=3, duration=2.0,
                        sampling=sampling, seed=5)
    table = pd.read_parquet(out / "runs.parquet")
    assert list(table["run_id"]) == [0, 1, 2]
    assert list(table["faulty"]) == [s.faulty for s in specs]
    assert table["error"].isna().all()
    summary = json.loads((out / "summary.json").read_text())["summary"]
    assert summary == json.loads(json.dumps(report.summary.as_dict()))
    assert report.summary.n_runs == 3
    assert report.summary.n_faulty == sum(s.faulty for s in specs)
    assert (out / "roc.png").exists() == (report.roc is not None)
    assert not (out / ".coopdiag.lock").exists()  # released by the with block


def test_a_scheduler_that_does_not_answer_leaves_no_new_folder(short: Scenario,
                                                               tmp_path: Path) -> None:
    out = tmp_path / "c"
    options = CampaignOptions(runs=1, scheduler="tcp://127.0.0.1:1", connect_timeout=0.2)
    with open_campaign(short, out, options) as camp:
        assert out.is_dir()
        with pytest.raises(SchedulerError, match=r"no Dask scheduler answered within 0\.2 s"):
            camp.run()
    assert not out.exists()


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"runs": 0}, r"CampaignOptions.runs: expected an integer >= 1, received 0"),
    ({"runs": 5, "max_runs": 4}, r"CampaignOptions.runs: 5 is more than the limit of 4 runs "
     r"\(CampaignOptions.max_runs\); raise CampaignOptions.max_runs"),
    ({"runs": 1, "max_runs": 0}, r"CampaignOptions.max_runs: expected an integer >= 1"),
    ({"runs": 1, "seed": -1}, r"CampaignOptions.seed: expected an integer in 0..2\^64-1"),
    ({"runs": 1, "seed": 2**64}, r"CampaignOptions.seed: expected an integer in 0..2\^64-1"),
    ({"runs": 1, "seed": True}, r"CampaignOptions.seed: expected an integer in 0..2\^64-1"),
    ({"runs": 1, "connect_timeout": float("nan")},
     r"CampaignOptions.connect_timeout: expected a finite number > 0 and <= 3600"),
    ({"runs": 1, "connect_timeout": 3601.0}, r"CampaignOptions.connect_timeout: expected"),
    ({"runs": 1, "workers": 0}, r"CampaignOptions.workers: expected an integer >= 1"),
    ({"runs": 1.0}, r"CampaignOptions.runs: expected an integer >= 1, received 1.0"),
    ({"runs": True}, r"CampaignOptions.runs: expected an integer >= 1, received True"),
    ({"runs": 1, "insecure": "yes"}, r"CampaignOptions.insecure: expected True or False"),
])
def test_bad_options_name_their_field(kwargs: dict[str, Any], message: str) -> None:
    # the library names the fields, as FaultSampling does (the command line maps to flags)
    with pytest.raises(ArgumentError, match=f"^{message}"):
        CampaignOptions(**kwargs)


def test_options_on_a_scheduler() -> None:
    # no local workers needed on a scheduler; an insecure address refused unless allowed
    assert CampaignOptions(runs=1, workers=0, scheduler="tcp://127.0.0.1:8786").parallel == 1
    assert CampaignOptions(runs=1, workers=3).parallel == 3
    with pytest.raises(SchedulerError, match="plain tcp:// to another host"):
        CampaignOptions(runs=1, scheduler="tcp://10.1.2.3:8786")
    CampaignOptions(runs=1, scheduler="tcp://10.1.2.3:8786", insecure=True)


def test_open_campaign_refuses_the_wrong_objects(short: Scenario, tmp_path: Path) -> None:
    with pytest.raises(ArgumentError, match="options: expected a CampaignOptions"):
        open_campaign(short, tmp_path / "c", {"runs": 1})  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match="sampling: expected a FaultSampling"):
        open_campaign(short, tmp_path / "c", CampaignOptions(runs=1), {})  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match=r"^scenario: expected a coopdiag Scenario .*str"
                       r".*load_scenario\('x.toml'\)"):
        open_campaign("x.toml", tmp_path / "c", CampaignOptions(runs=1))  # type: ignore[arg-type]
    assert not (tmp_path / "c").exists()


def test_open_campaign_refuses_a_bad_folder_before_any_run(short: Scenario,
                                                           tmp_path: Path) -> None:
    (tmp_path / "file").write_text("mine")
    with pytest.raises(ArgumentError, match=r"^folder .*: exists and is not a directory"):
        open_campaign(short, tmp_path / "file", CampaignOptions(runs=1))
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("mine")
    with pytest.raises(IntegrityError, match=r"holds files of its own .* and no campaign.json"):
        open_campaign(short, tmp_path / "mine", CampaignOptions(runs=1))
    assert sorted(p.name for p in (tmp_path / "mine").iterdir()) == ["notes.txt"]


def test_the_eta_uses_completed_runs_only() -> None:
    assert campaign_eta([], 10, 2) == "ETA unknown"
    assert campaign_eta([2.0, 4.0], 10, 2) == "ETA 15 s"  # 3 s a run, 10 runs, 2 at once
    assert campaign_eta([3.0], 1, 4) == "ETA 3 s"  # one left: no parallel speed-up
    assert campaign_eta([float("nan"), 5.0], 2, 1) == "ETA 10 s"  # a NaN time ignored


def test_a_campaign_whose_every_run_fails_is_an_error(short: Scenario, tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    # a kind the runs' process does not know (registered at run time in another process):
    # every run fails; no "successful" report with every value None
    from coopdiag.diagnosis.fault_kinds import (
        FaultKind,
        register_fault_kind,
        unregister_fault_kind,
    )

    register_fault_kind(FaultKind("toy-square", lambda tau, w: tau >= 0, "a toy kind"))
    try:
        sampling = FaultSampling(fault_free_share=0.0, kinds=("toy-square",))
        camp = open_campaign(short, tmp_path / "c", CampaignOptions(runs=2), sampling)
    finally:
        unregister_fault_kind("toy-square")  # as on a worker that never registered it
    monkeypatch.setattr(montecarlo, "run_campaign", _in_process())
    with camp, pytest.raises(CampaignFailedError) as info:
        camp.run()
    message = str(info.value)
    assert message.startswith("every run of the campaign failed (2 of 2); nothing was kept. "
                              "Run 0: ScenarioError: campaign scenario with run 0's fault: ")
    assert '"toy-square"' in message and "overrides" not in message
    assert "registered at run time is known to campaign workers only if a module" in message
    assert not (tmp_path / "c").exists()


def test_fault_sampling_is_exported_where_open_campaign_is() -> None:
    import coopdiag
    import coopdiag.workflows

    assert coopdiag.FaultSampling is FaultSampling is coopdiag.workflows.FaultSampling
    assert {"FaultSampling", "CampaignFailedError"} <= set(coopdiag.__all__)
    assert "FaultSampling" in coopdiag.workflows.__all__
