"""``results.nc``: a run's time series as netCDF-4 (xarray + h5netcdf), and reading it back.

Layout (docs/outputs.md)
----------------
Dimensions: ``time`` (T stored samples), ``robot`` (R), ``state`` (n = 6), ``output`` (p),
``input`` (r), ``fault`` (r), and for cooperative localization ``fix`` (K snapshot fixes),
``pair`` (m range pairs), ``beacon`` (a), ``xy`` (2) and ``end`` (2, the two nodes of a
pair).

================================  ==========================  =====================================
variable                          dimensions                  meaning
================================  ==========================  =====================================
``true_state``                    time, robot, state          plant state x
``state_estimate``                time, robot, state          observer estimate x_hat (16)-(17)
``reference_state``               time, robot, state          reference (position, heading, rates)
``measured_output``               time, robot, output         measured y
``applied_input``                 time, robot, input          wheel torques u (N m)
``injected_fault``                time, robot, fault          actuator fault f (N m)
``fault_estimate``                time, robot, fault          FAFE estimate f_hat (21)-(22)
``residual``                      time, robot                 filtered residual norm
``threshold``                     robot                       detection threshold
``alarm``                         time, robot                 residual alarm, per robot (bool)
``fix_time``                      fix                         time of each localization fix (s)
``fix_position``                  fix, robot, xy              snapshot cooperative-localization fix
``fix_true_position``             fix, robot, xy              true position at the fix
``fix_converged``                 fix, robot                  fix accepted (fix_status == ok)
``fix_status``                    fix, robot                  integrity status (int8, CF flags)
``range_measured``                fix, pair                   averaged ranges (NaN = dropout)
``range_pair``                    pair, end                   node indices into [beacons, robots]
``beacon_position``               beacon, xy                  beacon positions (m)
``fault_threshold``               robot, fault                threshold on |f_hat_j| (N m)
``fault_alarm``                   time, robot, fault          per-actuator |f_hat_j| alarm (bool)
================================  ==========================  =====================================

``fix_status``, ``fault_threshold`` and ``fault_alarm`` are written when the result has them
(every engine run does; a hand-built result without them omits the variable). The ``fault``
dimension is the actuator channel: ``fault_alarm[t, i, j]`` is actuator j of robot i
(0-based: channel ``f1`` is actuator 0; the integer coordinate ``actuator`` along ``fault``
gives it). ``fault_alarm`` carries ``flag_values`` (0, 1), ``flag_meanings``
(``no_alarm alarm``), ``ancillary_variables = "fault_threshold"``, ``persistence_s`` (the
scenario's ``fault_persistence``) and a ``comment``. ``alarm`` is the per-robot *residual*
alarm; ``fix_converged`` means the fix was *accepted* (``fix_status == 0``), not merely that
the solver converged.
``fix_status`` codes are those of :mod:`coopdiag.cooperation.integrity` (0 ok,
1 not_converged, 2 inconsistent, 3 ambiguous, 4 unlocalizable); its attributes
``flag_values``, ``flag_meanings`` (space-separated names, CF conventions) and
``flag_descriptions`` (one message per code, ``"; "``-separated) say so in the file.

Coordinates ``time``, ``robot`` (0-based index), ``state``/``output``/``input``/``fault``
(names), ``actuator`` (0-based index along ``fault``). Global attributes: ``seed``,
``scenario_toml`` (the TOML text of the scenario the run used), ``coopdiag_version``,
``wall_time_s``, ``run`` (a label).

``coopdiag demo`` stores the faulty run at the root of ``results.nc`` and the other two runs
as netCDF groups ``nominal`` and ``faulty_ftc`` of the same file (read them with
``read_results(path, group="nominal")``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Final

import numpy as np
import xarray as xr

from coopdiag.cooperation.integrity import STATUS_MESSAGES, STATUS_NAMES
from coopdiag.errors import DimensionError
from coopdiag.io.atomic import atomic_path
from coopdiag.io.manifest import verify_file
from coopdiag.io.scenario_file import scenario_to_toml
from coopdiag.simulation.result import SimulationResult

__all__ = [
    "read_results",
    "result_groups",
    "results_to_dataset",
    "write_results",
]

_ENGINE: Final = "h5netcdf"

# (dataset variable, SimulationResult attribute, dimensions, units, long name)
_VARIABLES: tuple[tuple[str, str, tuple[str, ...], str, str], ...] = (
    ("true_state", "state", ("time", "robot", "state"), "SI", "plant state x"),
    ("state_estimate", "estimate", ("time", "robot", "state"), "SI", "observer estimate x_hat"),
    ("reference_state", "reference", ("time", "robot", "state"), "SI", "reference state"),
    ("measured_output", "output", ("time", "robot", "output"), "SI", "measured output y"),
    ("applied_input", "input", ("time", "robot", "input"), "N m", "applied wheel torques u"),
    ("injected_fault", "fault", ("time", "robot", "fault"), "N m", "injected actuator fault f"),
    ("fault_estimate", "fault_estimate", ("time", "robot", "fault"), "N m", "fault estimate"),
    ("residual", "residual", ("time", "robot"), "1", "filtered residual norm"),
    ("threshold", "threshold", ("robot",), "1", "detection threshold"),
    ("alarm", "alarm", ("time", "robot"), "1",
     "residual alarm: the robot's filtered residual norm above its threshold, persistent "
     "(per robot; the per-actuator alarm is fault_alarm)"),
    ("fix_time", "fix_time", ("fix",), "s", "time of the localization fix"),
    ("fix_position", "fix_position", ("fix", "robot", "xy"), "m", "snapshot localization fix"),
    ("fix_true_position", "fix_true", ("fix", "robot", "xy"), "m", "true position at the fix"),
    ("fix_converged", "fix_converged", ("fix", "robot"), "1",
     "localization fix accepted (every integrity check passed: fix_status == ok), not "
     "only solver convergence"),
    ("range_measured", "ranges", ("fix", "pair"), "m", "measured (averaged) range"),
    ("range_pair", "pairs", ("pair", "end"), "1", "node indices into [beacons, robots]"),
    ("beacon_position", "beacons", ("beacon", "xy"), "m", "beacon position"),
)

# Written only when the result's attribute is not None (last item: the stored dtype).
_OPTIONAL: tuple[tuple[str, str, tuple[str, ...], str, str, type], ...] = (
    ("fix_status", "fix_status", ("fix", "robot"), "1",
     "localization integrity status of the robot's fix", np.int8),
    ("fault_threshold", "fault_threshold", ("robot", "fault"), "N m",
     "threshold on |f_hat_j| of each actuator", np.float64),
    ("fault_alarm", "fault_alarm", ("time", "robot", "fault"), "1",
     "per-actuator fault alarm: |f_hat_j| above fault_threshold, persistent (one flag per "
     "actuator; the per-robot residual alarm is alarm)", np.bool_),
)


def _status_attrs() -> dict[str, Any]:
    """CF flag attributes of ``fix_status`` (codes of coopdiag.cooperation.integrity)."""
    return {
        "flag_values": np.arange(len(STATUS_NAMES), dtype=np.int8),
        "flag_meanings": " ".join(STATUS_NAMES),
        "flag_descriptions": "; ".join(STATUS_MESSAGES),
    }


def _fault_alarm_attrs(result: SimulationResult) -> dict[str, Any]:
    """CF flag, ancillary and persistence attributes of ``fault_alarm``."""
    attrs: dict[str, Any] = {
        "flag_values": np.array([0, 1], dtype=np.int8),
        "flag_meanings": "no_alarm alarm",
        "ancillary_variables": "fault_threshold",
        "comment": "fault_alarm[t, i, j] is actuator j (0-based, coordinate actuator) of "
                   "robot i: fault channel f1 is actuator 0",
    }
    diagnosis = getattr(getattr(result, "scenario", None), "diagnosis", None)
    if diagnosis is not None:
        attrs["persistence_s"] = float(diagnosis.fault_persistence)
    return attrs


def _version() -> str:
    from coopdiag._version import __version__

    return __version__


def results_to_dataset(result: SimulationResult, *, run: str = "") -> xr.Dataset:
    """Convert a :class:`~coopdiag.simulation.SimulationResult` to an :class:`xarray.Dataset`.

    Parameters
    ----------
    result : SimulationResult
        A finished run (see the module docstring for the fields used).
    run : str
        Label stored in the ``run`` attribute (e.g. ``"faulty"``).

    Returns
    -------
    xarray.Dataset
        The layout of the module docstring.

    Raises
    ------
    DimensionError
        If an array's shape does not match the others (e.g. ``state`` is not (T, R, n)).
    """
    arrays: dict[str, np.ndarray] = {}
    for _, attr, _, _, _ in _VARIABLES:
        if not hasattr(result, attr):
            raise DimensionError(
                f"result.{attr}: expected a SimulationResult with field {attr!r}, "
                f"received {type(result).__name__} without it"
            )
        arrays[attr] = np.asarray(getattr(result, attr))
    optional = [v for v in _OPTIONAL if getattr(result, v[1], None) is not None]
    for _, attr, *_ in optional:
        arrays[attr] = np.asarray(getattr(result, attr))
    sizes: dict[str, int] = {}
    shapes = [(v[1], v[2]) for v in _VARIABLES] + [(v[1], v[2]) for v in optional]
    for attr, dims in shapes:
        a = arrays[attr]
        if a.ndim != len(dims):
            raise DimensionError(
                f"result.{attr}: expected {len(dims)} dimensions {dims}, received shape {a.shape}"
            )
        for d, s in zip(dims, a.shape, strict=True):
            if d in sizes and sizes[d] != s:
                raise DimensionError(
                    f"result.{attr}: dimension {d!r} has size {s}, but another field gives "
                    f"{sizes[d]} (shape {a.shape})"
                )
            sizes[d] = s
    names = {
        "state": tuple(result.state_names),
        "output": tuple(result.output_names),
        "input": tuple(result.input_names),
    }
    for dim, nm in names.items():
        if len(nm) != sizes[dim]:
            raise DimensionError(
                f"result.{dim}_names: expected {sizes[dim]} names, received {len(nm)}: {nm}"
            )
    fault_names = tuple(f"f{i + 1}" for i in range(sizes["fault"]))
    data_vars: dict[str, Any] = {}
    for var, attr, dims, units, long_name in _VARIABLES:
        if var == "fix_time":
            continue
        a = arrays[attr]
        if var == "range_pair":
            a = a.astype(np.int64)
        elif a.dtype != bool:  # booleans stay as they are
            a = a.astype(np.float64)
        data_vars[var] = xr.Variable(dims, a, attrs={"units": units, "long_name": long_name})
    for var, attr, dims, units, long_name, dtype in optional:
        extra = (_status_attrs() if var == "fix_status"
                 else _fault_alarm_attrs(result) if var == "fault_alarm" else {})
        data_vars[var] = xr.Variable(
            dims, arrays[attr].astype(dtype),
            attrs={"units": units, "long_name": long_name, **extra},
        )
    coords = {
        "time": ("time", np.asarray(result.time, dtype=np.float64), {"units": "s"}),
        "robot": ("robot", np.arange(sizes["robot"], dtype=np.int64)),
        "state": ("state", np.array(names["state"], dtype=object)),
        "output": ("output", np.array(names["output"], dtype=object)),
        "input": ("input", np.array(names["input"], dtype=object)),
        "fault": ("fault", np.array(fault_names, dtype=object)),
        "actuator": ("fault", np.arange(sizes["fault"], dtype=np.int64),
                     {"long_name": "actuator index (0-based) of the fault channel: fault f1 "
                                   "is actuator 0"}),
        "xy": ("xy", np.array(["x", "y"], dtype=object)),
        "fix_time": ("fix", np.asarray(arrays["fix_time"], dtype=np.float64), {"units": "s"}),
    }
    attrs = {
        "title": "coopdiag simulation results",
        "run": run,
        "seed": int(result.seed),
        "scenario_toml": scenario_to_toml(result.scenario),
        "coopdiag_version": _version(),
        "wall_time_s": float(result.wall_time_s),
    }
    return xr.Dataset(data_vars=data_vars, coords=coords, attrs=attrs)


def write_results(
    results: SimulationResult | Mapping[str, SimulationResult],
    path: str | os.PathLike[str],
    *,
    root: str | None = None,
) -> Path:
    """Write one run, or several runs as netCDF groups, to ``path`` atomically.

    Parameters
    ----------
    results : SimulationResult or mapping of str to SimulationResult
        One run (stored at the root), or runs by label: the run labelled ``root`` is stored
        at the root of the file and every other run in a group of its label.
    path : path-like
        Destination ``.nc`` file; its directory must exist.
    root : str, optional
        Label of the run for the root group when ``results`` is a mapping; default its first
        key.

    Returns
    -------
    pathlib.Path
        The destination.

    Raises
    ------
    DimensionError
        If a run's arrays are inconsistent (see :func:`results_to_dataset`).
    KeyError
        If ``root`` is not a key of ``results``.
    """
    if isinstance(results, Mapping):
        runs = dict(results)
        if not runs:
            raise DimensionError("results: expected at least one run, received an empty mapping")
        root_label = root if root is not None else next(iter(runs))
        if root_label not in runs:
            raise KeyError(f"root: {root_label!r} is not one of the runs {list(runs)}")
    else:
        root_label = root or ""
        runs = {root_label: results}
    datasets = {label: results_to_dataset(r, run=label) for label, r in runs.items()}
    with atomic_path(path) as tmp:
        datasets[root_label].to_netcdf(tmp, mode="w", engine=_ENGINE)
        for label, ds in datasets.items():
            if label != root_label:
                ds.to_netcdf(tmp, mode="a", group=label, engine=_ENGINE)
    return Path(path)


def read_results(path: str | os.PathLike[str], *, group: str | None = None) -> xr.Dataset:
    """Read a run from ``results.nc`` into memory.

    Parameters
    ----------
    path : path-like
        A file written by :func:`write_results`.
    group : str, optional
        A netCDF group (e.g. ``"nominal"`` in the demo's file); default the root run.

    Returns
    -------
    xarray.Dataset
        The layout of the module docstring, loaded (the file is closed on return).
        ``alarm``, ``fix_converged`` and ``fault_alarm`` are boolean again, ``fix_status``
        int8 with its flag attributes (absent from files of results without them).

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    IntegrityError
        If the output set's ``manifest.json`` beside it lists another size or SHA-256
        (the file was changed, damaged or belongs to another set; see
        :mod:`coopdiag.io.manifest`).
    OSError
        If the file or group cannot be read.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such results file")
    verify_file(p)
    with xr.open_dataset(p, engine=_ENGINE, group=group) as ds:
        return ds.load()


def result_groups(path: str | os.PathLike[str]) -> list[str]:
    """List the run groups stored in ``results.nc`` (besides the root run).

    Parameters
    ----------
    path : path-like
        A file written by :func:`write_results`.

    Returns
    -------
    list of str
        Group names, sorted (``["faulty_ftc", "nominal"]`` for the demo's file).

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    """
    import h5netcdf

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such results file")
    with h5netcdf.File(p, "r") as f:
        return sorted(f.groups)
