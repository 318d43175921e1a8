"""Settling time of a designed observer: its slowest mode against the run and ``max_settle``.

The error dynamics of the UIO + FAFE, linearized at ``φ̇ = 0``, are those of the (z, ξ)
Jacobian of the online equations (similar to the (e, e_f) error dynamics; see
:func:`~coopdiag.observers.online.check_step_size`), taken at 24 headings; a bare UIO's
are ``M``. Their slowest mode is the eigenvalue ``λ`` with the largest real part; its time
constant ``τ = −1 / Re λ`` and its 5 % settling time ``ln(20) τ ≈ 3.0 τ``: from any initial
error (or a fault step), that mode is within 5 % of its final value only after this time.

A design with a mode close to the imaginary axis (an invariant zero of the UIO near 0, a
learning rate ``Ψ`` close to 0) therefore cannot estimate anything within a run that is
shorter than its settling time: :func:`settle_check` reports it and refuses a design
slower than ``max_settle`` with :class:`~coopdiag.errors.SlowObserverError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from coopdiag.errors import ArgumentError, SlowObserverError
from coopdiag.observers.form import ObserverDesign
from coopdiag.observers.online import observer_eigenvalues, online_form

__all__ = ["SettleReport", "settle_check"]

#: 5 % settling time of a first-order mode, in time constants: ``ln(1 / 0.05)``.
SETTLE_5PCT_TAUS = math.log(20.0)


@dataclass(frozen=True)
class SettleReport:
    """The slowest mode of a designed observer.

    Attributes
    ----------
    slowest : complex
        Eigenvalue with the largest real part (< 0 for a stable design).
    time_constant : float
        ``τ = −1 / Re λ`` (s); ``inf`` if ``Re λ >= 0``.
    settle_5pct : float
        ``ln(20) τ`` (s).
    """

    slowest: complex
    time_constant: float
    settle_5pct: float

    def warning(self, duration: float) -> str | None:
        """A warning if the run is shorter than the settling time, else None.

        Parameters
        ----------
        duration : float
            Length of the run (s).

        Returns
        -------
        str or None
        """
        if self.settle_5pct <= duration:
            return None
        return (
            f"observer: its slowest mode (eigenvalue {_fmt(self.slowest)}) has the time "
            f"constant {self.time_constant:.4g} s and settles to 5 % in "
            f"{self.settle_5pct:.4g} s, longer than the run ({duration:g} s): the estimates "
            "do not converge within it; raise observer.decay or observer.psi, or run longer"
        )


def _fmt(z: complex) -> str:
    return f"{z.real:.4g}" if abs(z.imag) < 1e-12 else f"{z.real:.4g}{z.imag:+.4g}j"


def settle_check(
    design: ObserverDesign, Psi: ArrayLike | None = None, max_settle: float = math.inf
) -> SettleReport:
    """Slowest mode of a design; refuse it if it settles more slowly than ``max_settle``.

    Parameters
    ----------
    design : observer design
        Any design of :mod:`coopdiag.observers`.
    Psi : array_like, shape (r, r), optional
        Learning rate of the fault estimation; given (and ``r > 0``), the joint (z, ξ)
        modes are used, otherwise those of ``M``.
    max_settle : float
        Longest accepted 5 % settling time (s), > 0 (default: no limit).

    Returns
    -------
    SettleReport

    Raises
    ------
    SlowObserverError
        If ``ln(20) τ > max_settle``; the message names the eigenvalue, the time constant
        and the fix.
    DimensionError
        Not a design, a bad ``Psi``, or ``max_settle`` not a positive number.
    ArgumentError
        Not a design, or ``max_settle`` not a positive number.
    """
    m = float(max_settle)
    if not (m > 0) or math.isnan(m):
        raise ArgumentError(f"max_settle: expected a positive number, received {max_settle!r}")
    f = online_form(design)
    lam = observer_eigenvalues(design, Psi)
    # with fault channels the joint (z, xi) modes (the FAFE injection moves M's own)
    lam = lam[f.n:] if Psi is not None and f.r > 0 else lam[: f.n]
    slowest = complex(lam[int(np.argmax(lam.real))])
    tau = math.inf if slowest.real >= 0 else -1.0 / slowest.real
    rep = SettleReport(slowest, tau, SETTLE_5PCT_TAUS * tau)
    if rep.settle_5pct > m:
        raise SlowObserverError(
            f"observer: its slowest mode (eigenvalue {_fmt(slowest)}) has the time constant "
            f"{tau:.4g} s, so it settles to 5 % in {rep.settle_5pct:.4g} s > max_settle = "
            f"{m:g} s; move that mode left (raise observer.decay, choose observer.poles "
            "further left, or raise observer.psi), or raise observer.max_settle to accept it"
        )
    return rep
