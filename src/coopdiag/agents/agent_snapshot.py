"""A :class:`~coopdiag.agents.agent.RobotAgent`'s whole state as a JSON-serializable dict,
and back (docs/live.md, section "The agent": restart).

:func:`agent_snapshot` writes the state, :func:`check_snapshot` refuses a snapshot of
another robot or version, :func:`load_snapshot` puts a snapshot's state into a fresh agent;
:meth:`RobotAgent.snapshot` and :meth:`RobotAgent.restore` are the public doors.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from coopdiag.agents.types import SharedEstimate
from coopdiag.errors import DimensionError

if TYPE_CHECKING:
    from coopdiag.agents.agent import RobotAgent

__all__ = ["SNAPSHOT_VERSION", "agent_snapshot", "check_snapshot", "load_snapshot"]

#: Version of the snapshot layout; a snapshot of another version is refused.
SNAPSHOT_VERSION = 2


def _estimate_state(e: SharedEstimate) -> dict[str, Any]:
    return {"robot": e.robot, "t": e.t, "seq": e.seq, "pose": e.pose.tolist(),
            "cov": e.cov.tolist(), "trusted": e.trusted,
            "velocity": None if e.velocity is None else e.velocity.tolist()}


def _estimate_load(s: Mapping[str, Any]) -> SharedEstimate:
    return SharedEstimate(str(s["robot"]), float(s["t"]), int(s["seq"]),
                          np.asarray(s["pose"], dtype=np.float64),
                          np.asarray(s["cov"], dtype=np.float64), bool(s["trusted"]),
                          None if s["velocity"] is None else
                          np.asarray(s["velocity"], dtype=np.float64))


def agent_snapshot(agent: RobotAgent) -> dict[str, Any]:
    """The whole state as a JSON-serializable dict (floats exact through ``json``;
    infinities and NaN as ``None``)."""

    def num(v: float) -> float | None:
        return float(v) if math.isfinite(v) else None

    return {
        "version": SNAPSHOT_VERSION, "robot": agent.robot,
        "x": agent.x.tolist(), "P": agent.P.tolist(), "t_filter": num(agent.t_filter),
        "initialized": agent.initialized, "t_grid0": num(agent.t_grid0),
        "k_next": agent.k_next,
        "twist": None if agent.twist is None else agent.twist.tolist(),
        "t_twist": num(agent.t_twist), "gyro": num(agent.gyro), "t_gyro": num(agent.t_gyro),
        "commands": [[t, list(v)] for t, v in agent.commands],
        "yaw_unwrapped": num(agent.yaw_unwrapped),
        "neighbour_estimates": {k: _estimate_state(v)
                                for k, v in agent.neighbour_estimates.items()},
        "stale": sorted(agent.stale), "nis_recent": list(agent.nis_recent),
        "t_last_fix": num(agent.t_last_fix), "counts": dict(agent.counts),
        "events": list(agent.events), "seq": agent.seq,
        "t_next_publish": num(agent.t_next_publish),
        "diagnoser": agent.diagnoser.state(),
        "reloc": agent.reloc.state(), "rejected_run": agent.rejected_run,
    }


def check_snapshot(snapshot: Mapping[str, Any], robot: str) -> None:
    """Refuse a snapshot of another robot or of another version.

    Raises
    ------
    DimensionError
        A snapshot of another robot or of another version.
    """
    if snapshot.get("version") != SNAPSHOT_VERSION or snapshot.get("robot") != robot:
        raise DimensionError(
            f"snapshot: expected version {SNAPSHOT_VERSION} of robot {robot!r}, received "
            f"version {snapshot.get('version')!r} of {snapshot.get('robot')!r}; remove the "
            "state file to start this agent fresh")


def load_snapshot(a: RobotAgent, snapshot: Mapping[str, Any]) -> None:
    """Put the state of :func:`agent_snapshot` into ``a``, an agent just built.

    Raises
    ------
    DimensionError
        Missing keys or malformed values.
    """

    def num(v: Any, default: float) -> float:
        return default if v is None else float(v)

    try:
        s = snapshot
        a.x = np.asarray(s["x"], dtype=np.float64).reshape(3)
        a.P = np.asarray(s["P"], dtype=np.float64).reshape(3, 3)
        a.t_filter = num(s["t_filter"], math.nan)
        a.initialized = bool(s["initialized"])
        a.t_grid0 = num(s["t_grid0"], math.nan)
        a.k_next = int(s["k_next"])
        a.twist = None if s["twist"] is None else np.asarray(s["twist"], dtype=np.float64)
        a.t_twist = num(s["t_twist"], -math.inf)
        a.gyro = num(s["gyro"], math.nan)
        a.t_gyro = num(s["t_gyro"], -math.inf)
        a.commands = [(float(t), [float(x) for x in v]) for t, v in s["commands"]]
        a.yaw_unwrapped = num(s["yaw_unwrapped"], math.nan)
        a.neighbour_estimates = {str(k): _estimate_load(v)
                                 for k, v in s["neighbour_estimates"].items()}
        a.stale = set(s["stale"])
        a.nis_recent = [float(v) for v in s["nis_recent"]]
        a.t_last_fix = num(s["t_last_fix"], -math.inf)
        a.counts = {str(k): int(v) for k, v in s["counts"].items()}
        a.events = [str(e) for e in s["events"]]
        a.seq = int(s["seq"])
        a.t_next_publish = num(s["t_next_publish"], math.nan)
        a.diagnoser.load(s["diagnoser"])
        a.reloc.load(s["reloc"])
        a.rejected_run = int(s["rejected_run"])
        a.restored = a.initialized
    except (KeyError, TypeError, ValueError) as exc:
        raise DimensionError(f"snapshot: incomplete or malformed ({exc!r}); save it with "
                             "RobotAgent.snapshot of this version") from None
