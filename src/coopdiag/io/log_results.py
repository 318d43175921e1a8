"""``results.nc`` of a diagnosed log (``coopdiag diagnose``): layout and writer.

Same file format as a simulation's ``results.nc`` (:mod:`coopdiag.io.results`: netCDF-4 via
xarray + h5netcdf, written atomically, read back with
:func:`~coopdiag.io.results.read_results`); the variables are a log's.

Layout
------
Dimensions ``time`` (T, the fusion grid), ``robot`` (R), ``axis`` (2), ``twist`` (3),
``actuator`` (F, the largest input count; NaN padding), ``state`` (6; kinematic robots use
the first 4).

==================================  =========================  ===============================
variable                            dimensions                 meaning
==================================  =========================  ===============================
``position_estimate``               time, robot, axis          best estimate (smoothed where a
                                                               smoother runs), m
``position_estimate_causal``        time, robot, axis          filter-only estimate, m
``position_std``                    time, robot, axis          std of ``position_estimate``
``heading``                         time, robot                best yaw estimate, rad
``heading_causal``                  time, robot                filter-only yaw, rad
``localized``                       time, robot                pose determined (bool)
``velocity``                        time, robot, twist         body ``vx, vy, wz`` the
                                                               estimator used
``command``                         time, robot, actuator      inputs held from the commands
``fault_estimate``                  time, robot, actuator      FAFE estimate f_hat
``state_estimate``                  time, robot, state         observer x_hat
``residual``                        time, robot                filtered residual ``||e_y||``
``threshold``                       robot                      threshold (inf: not diagnosed)
``alarm``                           time, robot                residual alarm (bool)
``fault_threshold``                 robot, actuator            per-actuator threshold on
                                                               ``|f_hat_j|`` (inf: none)
``fault_alarm``                     time, robot, actuator      per-actuator alarm (bool)
``diagnosis_active``                time, robot                diagnosis armed (bool)
``diagnosed``                       robot                      the robot was diagnosed (bool)
``status``                          robot                      ``"diagnosed"`` or why not
``localization_trusted``            robot                      the fused estimate passed its
                                                               consistency check (bool)
``model``                           robot                      the team file's model
``actuator_name``                   robot, actuator            input names ("" = padding)
``actuator_unit``                   robot, actuator            their units
``true_position``, ``true_heading`` time, robot(, axis)        ground truth, when logged
==================================  =========================  ===============================

Coordinates: ``time`` float seconds **on the log's clock** (not shifted), ``robot`` the team
file's names, ``axis = ("x", "y")``, ``twist = ("vx", "vy", "wz")``. Attributes: ``source``,
``coopdiag_version``, ``team_toml``, ``warnings`` (one per line).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Final

import numpy as np
import xarray as xr

from coopdiag.io.atomic import atomic_path
from coopdiag.logs.result import LogDiagnosis

__all__ = ["log_results_to_dataset", "write_log_results"]

_ENGINE: Final = "h5netcdf"


def _version() -> str:
    from coopdiag._version import __version__

    return __version__


def _padded(rows: tuple[tuple[str, ...], ...], width: int) -> np.ndarray:
    out = np.full((len(rows), width), "", dtype=object)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


def log_results_to_dataset(diag: LogDiagnosis, *, team_toml: str = "") -> xr.Dataset:
    """The ``results.nc`` dataset of a diagnosed log (module docstring).

    Parameters
    ----------
    diag : LogDiagnosis
    team_toml : str
        The team file's text, stored as an attribute.

    Returns
    -------
    xarray.Dataset
    """
    f = diag.fusion
    F = diag.fault_estimate.shape[2]

    def var(dims: tuple[str, ...], a: Any, units: str, long_name: str) -> xr.Variable:
        arr = np.asarray(a)
        if arr.dtype != bool and arr.dtype != object:
            arr = arr.astype(np.float64)
        return xr.Variable(dims, arr, attrs={"units": units, "long_name": long_name})

    tr, ta = ("time", "robot"), ("time", "robot", "axis")
    data: dict[str, xr.Variable] = {
        "position_estimate": var(ta, diag.position, "m", "best position estimate"),
        "position_estimate_causal": var(ta, diag.position_causal, "m",
                                        "causal (filter-only) position estimate"),
        "position_std": var(ta, f.pose_std[:, :, :2], "m", "std of the position estimate"),
        "heading": var(tr, diag.heading, "rad", "best heading estimate"),
        "heading_causal": var(tr, f.pose_causal[:, :, 2], "rad", "causal heading estimate"),
        "localized": var(tr, f.localized.astype(bool), "1", "pose determined"),
        "velocity": var(("time", "robot", "twist"), f.velocity, "SI",
                        "body velocity used by the estimator"),
        "command": var(("time", "robot", "actuator"), diag.command, "SI",
                       "inputs held from the commands"),
        "fault_estimate": var(("time", "robot", "actuator"), diag.fault_estimate, "SI",
                              "FAFE fault estimate f_hat"),
        "state_estimate": var(("time", "robot", "state"), diag.state_estimate, "SI",
                              "observer state estimate x_hat"),
        "residual": var(tr, diag.residual, "1", "filtered residual norm"),
        "threshold": var(("robot",), diag.threshold, "1", "detection threshold"),
        "alarm": var(tr, diag.alarm.astype(bool), "1", "residual alarm"),
        "diagnosis_active": var(tr, diag.active.astype(bool), "1", "diagnosis armed"),
        "diagnosed": var(("robot",), np.array([x.diagnosed for x in diag.findings]), "1",
                         "the robot was diagnosed"),
        "localization_trusted": var(
            ("robot",), np.array([r not in f.untrusted for r in diag.robots], dtype=bool), "1",
            "the fused estimate passed its per-robot consistency check"),
        "status": var(("robot",), np.array([x.status for x in diag.findings], dtype=object),
                      "", "diagnosis status"),
        "model": var(("robot",), np.array(diag.models, dtype=object), "", "robot model"),
        "actuator_name": var(("robot", "actuator"), _padded(diag.actuator_names, F), "",
                             "input names"),
        "actuator_unit": var(("robot", "actuator"), _padded(diag.actuator_units, F), "",
                             "input units"),
    }
    if diag.fault_threshold is not None and diag.fault_alarm is not None:
        data["fault_threshold"] = var(("robot", "actuator"), diag.fault_threshold, "SI",
                                      "per-actuator threshold on |f_hat_j|")
        data["fault_alarm"] = var(("time", "robot", "actuator"),
                                  diag.fault_alarm.astype(bool), "1", "per-actuator alarm")
    if diag.truth is not None:
        data["true_position"] = var(ta, diag.truth[:, :, :2], "m", "true position")
        data["true_heading"] = var(tr, diag.truth[:, :, 2], "rad", "true heading")
    coords = {
        "time": ("time", np.asarray(diag.time, dtype=np.float64),
                 {"units": "s", "long_name": "time on the log's clock"}),
        "robot": ("robot", np.array(diag.robots, dtype=object)),
        "axis": ("axis", np.array(["x", "y"], dtype=object)),
        "twist": ("twist", np.array(["vx", "vy", "wz"], dtype=object)),
        "actuator": ("actuator", np.arange(F, dtype=np.int64)),
    }
    attrs = {
        "title": "coopdiag log diagnosis",
        "source": diag.source,
        "coopdiag_version": _version(),
        "team_toml": team_toml,
        "warnings": "\n".join(diag.warnings),
    }
    return xr.Dataset(data_vars=data, coords=coords, attrs=attrs)


def write_log_results(
    diag: LogDiagnosis, path: str | os.PathLike[str], *, team_toml: str = ""
) -> Path:
    """Write a diagnosed log's ``results.nc`` atomically.

    Parameters
    ----------
    diag : LogDiagnosis
    path : path-like
        Destination; its directory must exist.
    team_toml : str
        The team file's text.

    Returns
    -------
    pathlib.Path
    """
    ds = log_results_to_dataset(diag, team_toml=team_toml)
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, mode="w", engine=_ENGINE)
    return Path(path)
