"""On-disk store of a Monte-Carlo campaign: one file per finished run, then one table.

Layout of a campaign folder::

    .coopdiag.lock     held while a campaign runs (:class:`~coopdiag.io.lock.FolderLock`)
    campaign.json      what the campaign is (scenario text hash, seed, fault sampling)
    runs/run_000042.json   one finished run's row, naming its campaign, written atomically
    runs.parquet       all rows, one per run (written by :meth:`CampaignStore.consolidate`)
    summary.json       rates and means with confidence intervals
    quarantine/        damaged files moved out of the way, each with a ``.why.txt`` note

Every file is written atomically, so an interrupted campaign leaves only complete run
files; restarted with the same arguments it runs only the missing ids. A folder that holds
a *different* campaign (other scenario, seed or sampling) is refused rather than mixed, and
so is a folder another campaign is running in (the lock). The identity is written before
any run, and every run file carries the identity's hash (``campaign``): a run file of
another campaign, or one that is empty, truncated or not a row, is moved to
``quarantine/`` and its run is done again; so is an empty or unreadable ``campaign.json``
(it is written again, and then only run files naming this campaign are kept).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from coopdiag.errors import IntegrityError, ScenarioError
from coopdiag.io.atomic import atomic_path, atomic_write_text
from coopdiag.io.lock import FolderLock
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


_IDENTITY_KEYS = frozenset({"scenario_sha256", "seed", "sampling"})


def _identity_hash(identity: Mapping[str, Any]) -> str:
    text = json.dumps(identity, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def _load_json(path: Path) -> tuple[Any, str | None]:
    """(parsed content, None) or (None, what is wrong with the file)."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        return None, f"unreadable ({exc.strerror})"
    if not raw.strip():
        return None, "empty"
    try:
        return json.loads(raw.decode("utf-8")), None
    except UnicodeDecodeError:
        return None, "not UTF-8 text"
    except json.JSONDecodeError as exc:
        return None, f"truncated or not JSON ({exc.msg} at byte {exc.pos} of {len(raw)})"


class CampaignStore:
    """A campaign folder: finished runs, resumable.

    Parameters
    ----------
    root : path-like
        The campaign folder (created if missing).
    identity : mapping
        From :func:`campaign_identity`; stored in ``campaign.json`` on first use and
        compared on every later use.
    lock : bool
        Hold the folder's lock from here to :meth:`close` (use the store as a context
        manager); what a running campaign does. Default False (reading, tests).

    Attributes
    ----------
    campaign_id : str
        Hash of the identity, written into every run file.
    quarantined : list of str
        ``"<file>: <reason>"`` for each damaged file moved to ``quarantine/`` on opening.

    Raises
    ------
    ScenarioError
        If the folder holds a campaign with another identity.
    IntegrityError
        If ``campaign.json`` is JSON but not a campaign identity.
    FolderLockedError
        With ``lock=True``, if another live process holds the folder.

    ``check_row(row)`` (optional) says what is wrong with a loaded row (None: valid, e.g.
    :func:`~coopdiag.diagnosis.campaign_stats.row_problem`); a run file whose row it
    rejects is quarantined and redone like a truncated one.
    """

    def __init__(self, root: str | os.PathLike[str], identity: Mapping[str, Any], *,
                 lock: bool = False,
                 check_row: Callable[[dict[str, Any]], str | None] | None = None) -> None:
        self.root = Path(root)
        self._check_row = check_row
        self.runs_dir = self.root / "runs"
        self.identity = to_json_value(dict(identity))
        self.campaign_id = _identity_hash(self.identity)
        self.quarantined: list[str] = []
        self._lock: FolderLock | None = None
        if lock:
            self._lock = FolderLock(self.root, "campaign").acquire()
        try:
            self.runs_dir.mkdir(parents=True, exist_ok=True)
            restored = self._check_identity()
            self._done = self._scan(restored)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ opening
    def _check_identity(self) -> bool:
        """Compare or write ``campaign.json``; True if it had to be written again."""
        manifest = self.root / "campaign.json"
        restored = False
        if manifest.exists():
            stored, problem = _load_json(manifest)
            if problem is not None:
                self._quarantine(manifest, problem)
                restored = True
            elif not (isinstance(stored, dict) and set(stored) >= _IDENTITY_KEYS):
                raise IntegrityError(
                    f"{manifest}: corrupted, not a campaign identity (expected the keys "
                    f"{sorted(_IDENTITY_KEYS)}); move it away to start this campaign afresh"
                )
            elif stored != self.identity:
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
                return False
        atomic_write_text(manifest, json.dumps(self.identity, indent=2) + "\n")
        return restored

    def _scan(self, strict: bool) -> set[int]:
        """Ids of the intact run files of this campaign; the others are quarantined.

        A run file without a ``campaign`` field (written before run files named their
        campaign) is kept only while ``campaign.json`` is intact (``strict`` False).
        """
        ids = set()
        for p in sorted(self.runs_dir.glob(f"{_RUN_PREFIX}*.json")):
            stem = p.stem[len(_RUN_PREFIX) :]
            if not stem.isdigit():
                continue
            row, problem = _load_json(p)
            if problem is None:
                if not isinstance(row, dict) or row.get("run_id") != int(stem):
                    problem = f"not the row of run {int(stem)}"
                elif self._check_row is not None and (bad := self._check_row(row)):
                    problem = f"not a valid row ({bad})"
                elif row.get("campaign", None if strict else self.campaign_id) != \
                        self.campaign_id:
                    problem = (f"belongs to another campaign ({row.get('campaign')!r}, "
                               f"this one is {self.campaign_id!r})")
            if problem is None:
                ids.add(int(stem))
            else:
                self._quarantine(p, problem)
        return ids

    def _quarantine(self, path: Path, reason: str) -> None:
        qdir = self.root / "quarantine"
        qdir.mkdir(exist_ok=True)
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        dest = qdir / f"{path.name}.{stamp}"
        k = 1
        while dest.exists():
            dest = qdir / f"{path.name}.{stamp}.{k}"
            k += 1
        os.replace(path, dest)
        rel = path.relative_to(self.root).as_posix()
        atomic_write_text(dest.with_name(dest.name + ".why.txt"),
                          f"{rel}: {reason}; moved here on {stamp} and done again\n")
        self.quarantined.append(f"{rel}: {reason}")

    def close(self) -> None:
        """Release the folder's lock (if this store holds it)."""
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def __enter__(self) -> CampaignStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ runs
    def _path(self, run_id: int) -> Path:
        return self.runs_dir / f"{_RUN_PREFIX}{run_id:06d}.json"

    def done(self) -> set[int]:
        """Ids of the runs with an intact, finished row (successful or failed)."""
        return set(self._done)

    def write_row(self, row: Mapping[str, Any]) -> Path:
        """Store one finished run's row atomically, naming this campaign.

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
        record = {**to_json_value(dict(row)), "campaign": self.campaign_id}
        path = atomic_write_text(self._path(run_id), json.dumps(record) + "\n")
        self._done.add(run_id)
        return path

    def rows(self, n_runs: int | None = None) -> list[dict[str, Any]]:
        """All stored rows with ``run_id < n_runs`` (all when None), ordered by id.

        Raises
        ------
        IntegrityError
            If a run file was damaged after the store was opened.
        """
        out = []
        for i in sorted(i for i in self._done if n_runs is None or i < n_runs):
            row, problem = _load_json(self._path(i))
            if problem is not None or not isinstance(row, dict):
                raise IntegrityError(f"{self._path(i)}: {problem or 'not a row'}; run the "
                                     "campaign again to redo it")
            row.pop("campaign", None)
            out.append(row)
        return out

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
