"""On-disk store of a Monte-Carlo campaign: one file per finished run, then one table.

Layout of a campaign folder::

    campaign.json      what the campaign is (scenario text hash, seed, fault sampling)
    runs/run_000042.json   one finished run's row, written atomically as it arrives
    runs.parquet       all rows, one per run (written by :meth:`CampaignStore.consolidate`)
    summary.json       rates and means with confidence intervals

Every file is written atomically, so an interrupted campaign leaves only complete run
files; restarted with the same arguments it runs only the missing ids. A folder that holds
a *different* campaign (other scenario, seed or sampling) is refused rather than mixed.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from coopdiag.errors import ScenarioError
from coopdiag.io.atomic import atomic_path, atomic_write_text
from coopdiag.io.metrics import to_json_value

__all__ = ["CampaignStore", "campaign_identity"]

_RUN_PREFIX = "run_"


def campaign_identity(scenario_text: str, seed: int, sampling: Mapping[str, Any]) -> dict[str, Any]:
    """The identity of a campaign: what must match for a folder to be resumed.

    Parameters
    ----------
    scenario_text : str
        Canonical text of the scenario (e.g. its TOML dump).
    seed : int
        Campaign seed.
    sampling : mapping
        Fault-sampling parameters.

    Returns
    -------
    dict
        JSON-ready identity (the scenario enters as its SHA-256).
    """
    return {
        "scenario_sha256": hashlib.sha256(scenario_text.encode("utf-8")).hexdigest(),
        "seed": int(seed),
        "sampling": to_json_value(dict(sampling)),
    }


class CampaignStore:
    """A campaign folder: finished runs, resumable.

    Parameters
    ----------
    root : path-like
        The campaign folder (created if missing).
    identity : mapping
        From :func:`campaign_identity`; stored in ``campaign.json`` on first use and
        compared on every later use.

    Raises
    ------
    ScenarioError
        If the folder holds a campaign with another identity.
    """

    def __init__(self, root: str | os.PathLike[str], identity: Mapping[str, Any]) -> None:
        self.root = Path(root)
        self.runs_dir = self.root / "runs"
        self.identity = to_json_value(dict(identity))
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        manifest = self.root / "campaign.json"
        if manifest.exists():
            stored = json.loads(manifest.read_text("utf-8"))
            if stored != self.identity:
                diff = sorted(
                    k
                    for k in set(stored) | set(self.identity)
                    if stored.get(k) != self.identity.get(k)
                )
                raise ScenarioError(
                    f"{self.root}: holds another campaign (differs in {', '.join(diff)}); "
                    "use another --out folder, or the same scenario, seed and sampling to resume"
                )
        else:
            atomic_write_text(manifest, json.dumps(self.identity, indent=2) + "\n")

    def _path(self, run_id: int) -> Path:
        return self.runs_dir / f"{_RUN_PREFIX}{run_id:06d}.json"

    def done(self) -> set[int]:
        """Ids of the runs with a finished row (successful or failed)."""
        ids = set()
        for p in self.runs_dir.glob(f"{_RUN_PREFIX}*.json"):
            stem = p.stem[len(_RUN_PREFIX) :]
            if stem.isdigit():
                ids.add(int(stem))
        return ids

    def write_row(self, row: Mapping[str, Any]) -> Path:
        """Store one finished run's row atomically.

        Parameters
        ----------
        row : mapping
            Must hold an integer ``run_id``; values must be JSON-representable
            (numpy scalars and NaN are converted; NaN becomes null).

        Returns
        -------
        pathlib.Path
            The run file.
        """
        run_id = int(row["run_id"])
        return atomic_write_text(self._path(run_id), json.dumps(to_json_value(dict(row))) + "\n")

    def rows(self, n_runs: int | None = None) -> list[dict[str, Any]]:
        """All stored rows with ``run_id < n_runs`` (all when None), ordered by id."""
        ids = sorted(i for i in self.done() if n_runs is None or i < n_runs)
        return [json.loads(self._path(i).read_text("utf-8")) for i in ids]

    def consolidate(self, n_runs: int, summary: Mapping[str, Any]) -> tuple[Path, Path]:
        """Write ``runs.parquet`` (one row per run) and ``summary.json``, atomically.

        Parameters
        ----------
        n_runs : int
            Runs of this campaign (ids ``0 .. n_runs-1``).
        summary : mapping
            JSON-ready summary.

        Returns
        -------
        (pathlib.Path, pathlib.Path)
            The table and the summary paths.
        """
        import pandas as pd

        frame = pd.DataFrame(self.rows(n_runs))
        table = self.root / "runs.parquet"
        with atomic_path(table) as tmp:
            frame.to_parquet(tmp, index=False)
        summ = atomic_write_text(
            self.root / "summary.json", json.dumps(to_json_value(dict(summary)), indent=2) + "\n"
        )
        return table, summ
