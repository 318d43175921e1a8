"""The diagnosis grid of a recorded team: its names checked against the team file, the
fusion result on a uniform grid, the logged truth on it (used by ``pipeline.py``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from coopdiag.errors import DimensionError
from coopdiag.fusion.records import TeamLog
from coopdiag.fusion.result import FusionResult
from coopdiag.logs.signals import interpolate, unwrap_finite
from coopdiag.logs.team import TeamConfig

__all__ = ["check_names", "truth_poses", "uniform_grid"]

FloatArray = NDArray[np.float64]

#: relative spread of the grid steps accepted as uniform
_UNIFORM_RTOL = 1e-3


def check_names(log: TeamLog, team: TeamConfig, fusion: FusionResult) -> None:
    names = tuple(r.name for r in team.robots)
    for what, got in (("the log", log.robots), ("the fusion result", fusion.robots)):
        if tuple(got) != names:
            raise DimensionError(
                f"robots: the team file lists {list(names)}, {what} has {list(got)}; read the "
                "log with the same team file"
            )
    if fusion.time.size < 2:
        raise DimensionError(
            f"fusion: expected at least 2 output times, received {fusion.time.size}; the log "
            "is too short to diagnose"
        )


def uniform_grid(fusion: FusionResult) -> tuple[FusionResult, list[str]]:
    """The fusion result on a uniform grid (resampled linearly if its steps vary)."""
    t = fusion.time
    d = np.diff(t)
    dt = float(np.median(d))
    if not dt > 0:
        raise DimensionError("fusion.time: expected increasing output times")
    if np.max(np.abs(d - dt)) <= _UNIFORM_RTOL * dt:
        return fusion, []
    grid = t[0] + dt * np.arange(int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1)

    def lin(a: FloatArray, angle: bool = False) -> FloatArray:
        out = np.empty((grid.size, *a.shape[1:]))
        for i in range(a.shape[1]):
            v = a[:, i].copy()
            if angle:
                v[:, 2] = unwrap_finite(v[:, 2])
            out[:, i] = interpolate(t, v, grid)
            if angle:
                out[:, i, 2] = np.angle(np.exp(1j * out[:, i, 2]))  # wrapped, as given
        return out

    idx = np.searchsorted(t, grid, side="right") - 1
    res = replace(
        fusion, time=grid, pose=lin(fusion.pose, True), pose_causal=lin(fusion.pose_causal, True),
        pose_std=lin(fusion.pose_std), velocity=lin(fusion.velocity),
        localized=fusion.localized[idx],
    )
    return res, [f"the fusion grid was not uniform (steps {d.min():.4g} .. {d.max():.4g} s); "
                 f"resampled linearly onto a {dt:.4g} s grid"]


def truth_poses(log: TeamLog, grid: FloatArray) -> FloatArray | None:
    if all(s.truth is None for s in log.streams):
        return None
    out = np.full((grid.size, log.n_robots, 3), np.nan)
    for i, s in enumerate(log.streams):
        if s.truth is not None and s.truth.t.size > 1:
            pose = s.truth.pose.copy()
            pose[:, 2] = np.unwrap(pose[:, 2])
            v = interpolate(s.truth.t, pose, grid)
            v[:, 2] = np.angle(np.exp(1j * v[:, 2]))
            out[:, i] = v
    return out
