"""``metrics.json``: layout, JSON conversion (NaN -> null) and the demo's key provenance.

Layout (docs/outputs.md)
----------------
* Top-level keys hold JSON scalars (numbers, booleans, ``null``) for the run as a whole:
  errors are maxima over robots, fault keys refer to the faulty robot.
* ``per_robot`` is an object holding the same keys as lists (one entry per robot).
* ``faults`` is a list with one object per injected fault (``robot``, ``actuator``,
  ``kind``, ``start``, ``detected``, ``detection_delay_s``, ``isolated_actuators`` (list of
  int), ``isolated_correctly``, ``size_estimate`` (a number, or for a ramp an object
  ``{"slope", "final"}``), ``settle_5pct_s``; see :mod:`coopdiag.diagnosis.metrics`).
* ``warnings`` is a list of strings, one per warning (the notes the report shows: phi_dot
  outside the design range, lost fixes, a slow observer, ...). The demo's top-level list
  holds every run's warnings, each prefixed with its run (``"faulty: ..."``).
* ``coopdiag demo`` adds each run's full set (its own scalars and ``per_robot``) under
  ``nominal``, ``faulty`` and ``faulty_ftc``; its top-level keys are taken, key by key, from
  the run given by :data:`DEMO_KEY_SOURCE`.

Non-finite numbers (NaN, ±inf) become ``null``: JSON has no NaN, and ``json.dumps`` would
otherwise write the invalid token ``NaN``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from coopdiag.io.atomic import atomic_write_text

__all__ = [
    "DEMO_KEY_SOURCE",
    "DEMO_RUNS",
    "demo_metrics",
    "metrics_to_json",
    "read_metrics",
    "to_json_value",
    "validate_metrics",
    "write_metrics",
]

#: The three runs of ``coopdiag demo``, in order.
DEMO_RUNS: tuple[str, ...] = ("nominal", "faulty", "faulty_ftc")

#: Which demo run each top-level key comes from (docs/outputs.md). Keys not listed come from the
#: ``faulty`` run (the run stored at the root of ``results.nc``). The localization keys
#: are not fixed by docs/outputs.md; they come from the nominal run, as the paper's §6.1 does.
DEMO_KEY_SOURCE: Mapping[str, str] = {
    "false_alarms": "nominal",
    "nominal_fault_estimate_max": "nominal",
    "position_estimate_max_error_m": "nominal",
    "localization_rmse_m": "nominal",
    "localization_max_error_m": "nominal",
    "fault_detected": "faulty",
    "fault_detection_delay_s": "faulty",
    "isolated_actuator": "faulty",
    "fault_estimate_settle_5pct_s": "faulty",
    "tracking_error_max_m": "faulty_ftc",
}
_DEFAULT_SOURCE = "faulty"


def to_json_value(x: Any) -> Any:
    """Convert a metric value to plain JSON data (NaN and ±inf become ``None``).

    Parameters
    ----------
    x : Any
        A Python or numpy scalar, an array, or a (nested) list/tuple/mapping of those.

    Returns
    -------
    Any
        ``None``, ``bool``, ``int``, ``float``, ``str``, ``list`` or ``dict``.

    Raises
    ------
    TypeError
        If a value has no JSON representation.
    """
    if x is None or isinstance(x, (bool, str)):
        return x
    if isinstance(x, np.ndarray):
        return [to_json_value(v) for v in x.tolist()]
    if isinstance(x, np.generic):
        return to_json_value(x.item())
    if isinstance(x, int):
        return int(x)
    if isinstance(x, float):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, Mapping):
        return {str(k): to_json_value(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_json_value(v) for v in x]
    raise TypeError(f"metric value {x!r} ({type(x).__name__}) has no JSON representation")


def _is_scalar(v: Any) -> bool:
    return v is None or isinstance(v, (bool, int, float))


#: Top-level keys that hold lists rather than scalars.
_LIST_KEYS: tuple[str, ...] = ("faults", "findings", "warnings")


def _check_lists(m: Mapping[str, Any], where: str) -> None:
    w = m.get("warnings")
    if w is not None and not (isinstance(w, list) and all(isinstance(x, str) for x in w)):
        raise ValueError(f"metrics{where}['warnings']: expected a list of strings, received {w!r}")
    for key, what in (("faults", "fault"), ("findings", "finding")):
        fl = m.get(key)
        if fl is not None and not (isinstance(fl, list) and all(isinstance(x, dict)
                                                                for x in fl)):
            raise ValueError(
                f"metrics{where}[{key!r}]: expected a list of objects (one per {what}), "
                f"received {fl!r}"
            )


def _check_run_set(m: Mapping[str, Any], where: str, nested: tuple[str, ...]) -> None:
    _check_lists(m, where)
    for k, v in m.items():
        if k == "per_robot" or k in nested or k in _LIST_KEYS:
            continue
        if not _is_scalar(v):
            raise ValueError(
                f"metrics{where}[{k!r}]: expected a JSON scalar (number, boolean or null), "
                f"received {type(v).__name__}; put per-robot values under 'per_robot'"
            )
    pr = m.get("per_robot")
    if pr is None:
        return
    if not isinstance(pr, Mapping):
        raise ValueError(
            f"metrics{where}['per_robot']: expected an object of lists, "
            f"received {type(pr).__name__}"
        )
    lengths = set()
    for k, v in pr.items():
        if not isinstance(v, list) or not all(_is_scalar(x) for x in v):
            raise ValueError(
                f"metrics{where}['per_robot'][{k!r}]: expected a list of JSON scalars, "
                f"received {v!r}"
            )
        lengths.add(len(v))
    if len(lengths) > 1:
        raise ValueError(
            f"metrics{where}['per_robot']: expected lists of one length (one entry per "
            f"robot), received lengths {sorted(lengths)}"
        )


def validate_metrics(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """Convert to JSON data and check the docs/outputs.md layout.

    Parameters
    ----------
    metrics : mapping
        A run's metrics (``SimulationResult.metrics()``) or the demo's composition.

    Returns
    -------
    dict
        Plain JSON data (NaN -> ``None``), same key order.

    Raises
    ------
    ValueError
        If a top-level value is not a scalar (other than ``per_robot``, ``faults``,
        ``warnings`` and the demo run sets), ``per_robot`` is not an object of equal-length
        lists of scalars, ``faults`` is not a list of objects or ``warnings`` not a list of
        strings.
    TypeError
        If a value has no JSON representation.
    """
    if not isinstance(metrics, Mapping):
        raise TypeError(f"metrics: expected a mapping, received {type(metrics).__name__}")
    data: dict[str, Any] = to_json_value(metrics)
    runs = tuple(k for k in DEMO_RUNS if k in data)
    _check_run_set(data, "", runs)
    for run in runs:
        sub = data[run]
        if not isinstance(sub, dict):
            raise ValueError(
                f"metrics[{run!r}]: expected a run's metric set (an object), "
                f"received {type(sub).__name__}"
            )
        _check_run_set(sub, f"[{run!r}]", ())
    return data


def metrics_to_json(metrics: Mapping[str, Any]) -> str:
    """Return the ``metrics.json`` text (validated, NaN -> ``null``, 2-space indent).

    Parameters
    ----------
    metrics : mapping
        See :func:`validate_metrics`.

    Returns
    -------
    str
        Strict JSON (no ``NaN``/``Infinity`` tokens), ending in a newline.

    Raises
    ------
    ValueError, TypeError
        As :func:`validate_metrics`.
    """
    data = validate_metrics(metrics)
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def write_metrics(metrics: Mapping[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write ``metrics.json`` atomically.

    Parameters
    ----------
    metrics : mapping
        See :func:`validate_metrics`.
    path : path-like
        Destination; its directory must exist.

    Returns
    -------
    pathlib.Path
        The destination.

    Raises
    ------
    ValueError, TypeError
        As :func:`validate_metrics` (nothing is written then).
    """
    return atomic_write_text(path, metrics_to_json(metrics))


def read_metrics(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a ``metrics.json`` file.

    Parameters
    ----------
    path : path-like
        The file.

    Returns
    -------
    dict
        Its content (``null`` read as ``None``).

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    json.JSONDecodeError
        If it is not valid JSON.
    """
    with open(path, encoding="utf-8") as fh:
        data: dict[str, Any] = json.load(fh)
    return data


def demo_metrics(
    nominal: Mapping[str, Any], faulty: Mapping[str, Any], faulty_ftc: Mapping[str, Any]
) -> dict[str, Any]:
    """Compose the demo's ``metrics.json`` from its three runs (docs/outputs.md).

    Parameters
    ----------
    nominal, faulty, faulty_ftc : mapping
        Each run's metrics (top-level scalars and ``per_robot``).

    Returns
    -------
    dict
        Top-level scalars, ``faults`` and ``per_robot`` lists taken key by key from the run
        named in :data:`DEMO_KEY_SOURCE` (default ``faulty``), ``warnings`` of all three
        runs (prefixed with the run), then each run's full set under ``nominal``,
        ``faulty``, ``faulty_ftc``.

    Raises
    ------
    ValueError, TypeError
        If a run's metrics do not have the layout of :func:`validate_metrics`.
    """
    runs = {
        "nominal": validate_metrics(nominal),
        "faulty": validate_metrics(faulty),
        "faulty_ftc": validate_metrics(faulty_ftc),
    }
    keys: list[str] = []
    for m in runs.values():
        for k in m:
            if k != "per_robot" and k not in keys:
                keys.append(k)
    out: dict[str, Any] = {}
    per_robot: dict[str, Any] = {}
    for k in keys:
        if k == "warnings":
            out[k] = [f"{label}: {w}" for label, m in runs.items() for w in m.get(k) or []]
            continue
        src = runs[DEMO_KEY_SOURCE.get(k, _DEFAULT_SOURCE)]
        out[k] = src.get(k)
        pr = src.get("per_robot", {})
        if k in pr:
            per_robot[k] = pr[k]
    out["per_robot"] = per_robot
    out.update(runs)
    return validate_metrics(out)
