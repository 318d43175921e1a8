"""The campaign folder: resumable rows, identity check, consolidated table."""

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from coopdiag.errors import ScenarioError
from coopdiag.io.campaign_store import CampaignStore, campaign_identity


def _ident(seed: int = 0, text: str = "scenario") -> dict[str, object]:
    return campaign_identity(text, seed, {"fault_free_share": 0.2})


def test_rows_survive_a_restart(tmp_path: Path) -> None:
    store = CampaignStore(tmp_path, _ident())
    store.write_row({"run_id": 3, "x": np.float64(1.5), "y": math.nan, "error": None})
    store.write_row({"run_id": 1, "x": 2.0, "y": 0.0, "error": "ValueError: bad"})
    again = CampaignStore(tmp_path, _ident())
    assert again.done() == {1, 3}
    rows = again.rows()
    assert [r["run_id"] for r in rows] == [1, 3]
    assert rows[1]["y"] is None and rows[1]["x"] == 1.5
    assert again.rows(n_runs=2) == [rows[0]]


@pytest.mark.parametrize("other", [_ident(seed=1), _ident(text="another scenario")])
def test_another_campaign_is_refused(tmp_path: Path, other: dict[str, object]) -> None:
    CampaignStore(tmp_path, _ident())
    with pytest.raises(ScenarioError, match="another campaign"):
        CampaignStore(tmp_path, other)


def test_consolidate_writes_one_row_per_run(tmp_path: Path) -> None:
    store = CampaignStore(tmp_path, _ident())
    for i in range(4):
        store.write_row({"run_id": i, "delay": 0.1 * i if i else None, "error": None})
    table, summary = store.consolidate(3, {"n_runs": 3, "rate": math.nan})
    frame = pd.read_parquet(table)
    assert list(frame["run_id"]) == [0, 1, 2]
    assert summary.read_text().count("null") == 1
    assert not list(tmp_path.glob("*.tmp*"))


# ---------------------------------------------------------------------- hardening


def test_run_files_name_their_campaign_and_the_lock_is_held(tmp_path: Path) -> None:
    from coopdiag.errors import FolderLockedError

    with CampaignStore(tmp_path, _ident(), lock=True) as store:
        path = store.write_row({"run_id": 0, "error": None})
        assert json.loads(path.read_text())["campaign"] == store.campaign_id
        assert store.rows() == [{"run_id": 0, "error": None}]
        with pytest.raises(FolderLockedError, match=r"in use by another campaign \(pid"):
            CampaignStore(tmp_path, _ident(), lock=True)
        # the identity is on disk before any run of the second campaign could start
        assert json.loads((tmp_path / "campaign.json").read_text()) == _ident()
    CampaignStore(tmp_path, _ident(), lock=True).close()  # released


@pytest.mark.parametrize(("content", "reason"), [
    ("", "empty"),
    ('{"run_id": 2, "x": 1.', "truncated or not JSON"),
    (b"\xff\xfe", "not UTF-8"),
    ('{"run_id": 5}', "not the row of run 2"),
    ('{"run_id": 2, "campaign": "0123456789abcdef"}', "belongs to another campaign"),
])
def test_a_damaged_run_file_is_quarantined_and_redone(tmp_path: Path, content: str | bytes,
                                                      reason: str) -> None:
    store = CampaignStore(tmp_path, _ident())
    store.write_row({"run_id": 1, "error": None})
    bad = tmp_path / "runs" / "run_000002.json"
    bad.write_bytes(content if isinstance(content, bytes) else content.encode())
    again = CampaignStore(tmp_path, _ident())
    assert again.done() == {1}  # run 2 is to be done again
    assert len(again.quarantined) == 1 and reason in again.quarantined[0]
    assert not bad.exists()
    q = sorted(p.name for p in (tmp_path / "quarantine").iterdir())
    assert len(q) == 2 and q[0].startswith("run_000002.json.") and q[1].endswith(".why.txt")
    assert reason in (tmp_path / "quarantine" / q[1]).read_text()


def test_an_empty_campaign_json_is_quarantined_and_only_this_campaigns_runs_kept(
        tmp_path: Path) -> None:
    store = CampaignStore(tmp_path, _ident())
    store.write_row({"run_id": 0, "error": None})
    other = CampaignStore(tmp_path / "elsewhere", _ident(seed=9))
    other.write_row({"run_id": 1, "error": None})
    (tmp_path / "elsewhere" / "runs" / "run_000001.json").replace(
        tmp_path / "runs" / "run_000001.json")  # a run of another campaign slipped in
    (tmp_path / "runs" / "run_000003.json").write_text('{"run_id": 3, "error": null}')  # legacy
    (tmp_path / "campaign.json").write_text("")
    again = CampaignStore(tmp_path, _ident())
    assert again.done() == {0}
    assert [q.split(":")[0] for q in again.quarantined] == [
        "campaign.json", "runs/run_000001.json", "runs/run_000003.json"]
    assert json.loads((tmp_path / "campaign.json").read_text()) == _ident()


def test_a_campaign_json_that_is_not_an_identity_is_refused(tmp_path: Path) -> None:
    from coopdiag.errors import IntegrityError

    (tmp_path / "campaign.json").write_text("[1, 2]")
    with pytest.raises(IntegrityError, match="corrupted, not a campaign identity"):
        CampaignStore(tmp_path, _ident())
