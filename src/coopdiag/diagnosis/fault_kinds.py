"""The fault kinds coopdiag knows, by name: one entry per kind (the fault-kind registry).

Every place that names a fault kind derives from this table: the scenario's
``[[faults]] kind`` (:class:`~coopdiag.simulation.scenario_faults.FaultConfig`), the fault
profile the engine injects (:func:`coopdiag.simulation.profiles.fault_profile`), the
settling time and size estimate of the metrics (:mod:`coopdiag.diagnosis.metrics`), the
kinds a Monte-Carlo campaign samples (:class:`~coopdiag.simulation.montecarlo.FaultSampling`,
``coopdiag campaign --fault-kinds``) and the paper's targets
(:func:`coopdiag.report.targets.run_targets`). Adding a fault kind is one
:func:`register_fault_kind` call (docs/architecture.md, "Where to add"); an unknown name
raises :class:`~coopdiag.errors.ArgumentError` everywhere, never falls back to another kind.

A kind sees a fault through its shape parameters (:class:`FaultShape`: ``start``,
``magnitude``, ``ramp_time``, ``period``, ``duty``; the fields of ``FaultConfig`` and of
``FaultWindow``). The built-in kinds:

- ``abrupt``: a step of ``magnitude`` at ``start``; settles from the onset; its size is the
  mean estimate from the settling instant (:func:`~coopdiag.diagnosis.detection.identify`);
- ``ramp`` (incipient): rises linearly to ``magnitude`` over ``ramp_time``; its size is
  ``{"slope", "final"}`` (:func:`~coopdiag.diagnosis.identification.ramp_slope`, the mean
  after the ramp); its settling includes the ramp, so the paper's 4 s settling target does
  not apply;
- ``intermittent``: ``magnitude`` during the first ``duty * period`` of every ``period``;
  settling is the longest within one on-phase, each timed from its own switch-on; its size
  is the on-amplitude (:func:`~coopdiag.diagnosis.identification.on_amplitude`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from coopdiag.diagnosis.detection import identify, settle_time
from coopdiag.diagnosis.identification import on_amplitude, ramp_slope
from coopdiag.errors import ArgumentError

__all__ = [
    "FaultKind",
    "FaultShape",
    "fault_kind",
    "fault_kind_names",
    "register_fault_kind",
    "unregister_fault_kind",
]

FloatArray = NDArray[np.float64]


class FaultShape(Protocol):
    """What a kind reads of a fault (``FaultConfig`` and ``FaultWindow`` both have it)."""

    @property
    def start(self) -> float: ...
    @property
    def magnitude(self) -> float: ...
    @property
    def ramp_time(self) -> float: ...
    @property
    def period(self) -> float: ...
    @property
    def duty(self) -> float: ...


#: ``shape(tau, fault)``: the unit profile at ``tau = t - start >= 0`` (times ``magnitude``
#: is the fault; the window ``[start, end)`` is applied by the caller).
ShapeFn = Callable[[FloatArray, FaultShape], FloatArray]
#: ``settle(t, f_hat, f, fault, cut, tol)``: seconds after the onset, or None.
SettleFn = Callable[[FloatArray, FloatArray, FloatArray, FaultShape, float, float], float | None]
#: ``size(t, f_hat, fault, t_from, cut, base)``: (the ``size_estimate`` entry, its scalar).
SizeFn = Callable[[FloatArray, FloatArray, FaultShape, float, float, float],
                  tuple[Any, float | None]]


def _minus(v: float | None, base: float) -> float | None:
    return None if v is None else float(v - base)


def _settle_from_onset(t: FloatArray, fh: FloatArray, f: FloatArray, w: FaultShape,
                       cut: float, tol: float) -> float | None:
    return settle_time(t, fh, f, w.start, cut, tol, w.magnitude)


def _level(t: FloatArray, fh: FloatArray, w: FaultShape, t_from: float, cut: float,
           base: float) -> tuple[Any, float | None]:
    level = _minus(identify(t, fh, t_from, cut), base)
    return level, level


@dataclass(frozen=True)
class FaultKind:
    """One fault kind: its name, its profile and how the metrics grade it.

    Parameters
    ----------
    name : str
        The name scenario files use (``kind = "abrupt"``).
    shape : callable
        ``shape(tau, fault) -> ndarray``: the profile divided by ``magnitude`` at the times
        ``tau = t - start`` (``tau >= 0``; vectorized), reading the fault's shape
        parameters (:class:`FaultShape`).
    description : str
        One line (docs, ``coopdiag campaign --help``).
    settle : callable
        ``settle(t, f_hat, f, fault, cut, tol) -> float | None``: the settling time of one
        estimate channel against the injected fault up to ``cut`` (default: from the onset,
        :func:`~coopdiag.diagnosis.detection.settle_time`).
    size : callable
        ``size(t, f_hat, fault, t_from, cut, base) -> (estimate, scalar)``: the
        ``size_estimate`` of the metrics (JSON-ready) and the scalar estimate of the
        fault's ``magnitude`` (``identified_fault_size``); ``base`` (the channel's level
        before the onset) is subtracted from levels (default: the mean from ``t_from``).
    settle_target : str or None
        What the paper's 4 s settling target is timed from (``"the onset"``), or None when
        that target does not apply to the kind (a ramp's settling includes its ramp).
    """

    name: str
    shape: ShapeFn = field(compare=False)
    description: str = ""
    settle: SettleFn = field(default=_settle_from_onset, compare=False)
    size: SizeFn = field(default=_level, compare=False)
    settle_target: str | None = "the onset"


_FAULT_KINDS: dict[str, FaultKind] = {}


def register_fault_kind(kind: FaultKind) -> FaultKind:
    """Add a fault kind (scenario, profiles, metrics, campaigns and targets then know it).

    The table is per process: a Monte-Carlo campaign's Dask workers know a kind only if
    a module they import registers it at import time (a module of coopdiag, or of your
    package imported by the scenario's code path; ``if __name__ == "__main__"`` of a
    script is not run on the workers). A kind they do not know fails every run, and
    :meth:`coopdiag.workflows.Campaign.run` then raises
    :class:`~coopdiag.errors.CampaignFailedError` with the first run's error.

    Parameters
    ----------
    kind : FaultKind

    Returns
    -------
    FaultKind
        ``kind``.

    Raises
    ------
    ArgumentError
        A kind of that name is already registered, or the name is empty.
    """
    if not kind.name or kind.name in _FAULT_KINDS:
        raise ArgumentError(
            f"register_fault_kind: the name {kind.name!r} is empty or already registered "
            f"({list(_FAULT_KINDS)}); choose another"
        )
    _FAULT_KINDS[kind.name] = kind
    return kind


def unregister_fault_kind(name: str) -> None:
    """Remove a registered kind (tests that register a toy kind clean up with this)."""
    _FAULT_KINDS.pop(name, None)


def fault_kind_names() -> tuple[str, ...]:
    """Registered fault-kind names, in registration order."""
    return tuple(_FAULT_KINDS)


def fault_kind(name: str) -> FaultKind:
    """The registered fault kind of that name.

    Raises
    ------
    ArgumentError
        An unknown name (the message lists the known ones).
    """
    kind = _FAULT_KINDS.get(name) if isinstance(name, str) else None
    if kind is None:
        raise ArgumentError(
            f"fault kind: expected one of {list(_FAULT_KINDS)}, received {name!r} "
            "(register a new kind with coopdiag.diagnosis.fault_kinds.register_fault_kind)"
        )
    return kind


# ---------------------------------------------------------------- the built-in kinds
def _ramp_shape(tau: FloatArray, w: FaultShape) -> FloatArray:
    return np.clip(tau / w.ramp_time, 0.0, 1.0)


def _ramp_size(t: FloatArray, fh: FloatArray, w: FaultShape, t_from: float, cut: float,
               base: float) -> tuple[Any, float | None]:
    ramp_end = w.start + w.ramp_time
    slope = ramp_slope(t, fh, w.start + 0.5 * w.ramp_time, min(ramp_end, cut))
    final = _minus(identify(t, fh, max(t_from, ramp_end), cut), base) if ramp_end < cut else None
    return {"slope": slope, "final": final}, final


def _on_shape(tau: FloatArray, w: FaultShape) -> FloatArray:
    return (np.mod(tau, w.period) < w.duty * w.period).astype(np.float64)


def _phase_settle(t: FloatArray, fh: FloatArray, f: FloatArray, w: FaultShape, cut: float,
                  tol: float) -> float | None:
    """Intermittent fault: the longest settling time within one on-phase.

    Each complete on-phase ``[start + k period, start + (k + duty) period)`` ending at or
    before ``cut`` is timed from its own switch-on (:func:`settle_time`); the largest is
    returned. None when there is no complete on-phase or one never settles.
    """
    on_len = w.duty * w.period
    times: list[float] = []
    k = 0
    while w.start + k * w.period + on_len <= cut + 1e-9:
        s0 = w.start + k * w.period
        st = settle_time(t, fh, f, s0, s0 + on_len, tol, w.magnitude)
        if st is None:
            return None
        times.append(st)
        k += 1
    return max(times) if times else None


def _on_size(t: FloatArray, fh: FloatArray, w: FaultShape, t_from: float, cut: float,
             base: float) -> tuple[Any, float | None]:
    # (does not use t_from: it averages every on-phase)
    amp = _minus(on_amplitude(t, fh, w.start, cut, w.period, w.duty), base)
    return amp, amp


register_fault_kind(FaultKind(
    "abrupt", lambda tau, _w: np.ones_like(tau), "a step of magnitude at start"))
register_fault_kind(FaultKind(
    "ramp", _ramp_shape, "incipient: rises linearly to magnitude over ramp_time",
    size=_ramp_size, settle_target=None))
register_fault_kind(FaultKind(
    "intermittent", _on_shape, "magnitude during the first duty x period of every period",
    settle=_phase_settle, size=_on_size, settle_target="each on-phase"))
