"""The campaign folder: resumable rows, identity check, consolidated table."""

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
