"""The seam between observer designs and the online equations: :class:`OnlineForm`.

Every design of :mod:`coopdiag.observers` has an ``online_form()`` method (the
:class:`ObserverDesign` protocol) returning the matrices the RK4 step of
:mod:`coopdiag.observers.online` integrates. A new observer plugs in by giving that method;
nothing else dispatches on its type.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

__all__ = ["ObserverDesign", "OnlineForm"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class OnlineForm:
    """The matrices of the online equations (module docstring); ``None`` = absent term.

    Attributes
    ----------
    C, Ly, M : ndarray
        Output matrix, ``L_y``, ``M``.
    Py0, Py1 : ndarray, Py1 optional
        ``P_y(φ̇) = Py0 + φ̇ Py1``.
    N0, Nc, Ns : ndarray, Nc/Ns optional
        Input channel ``N(φ) = N0 + cos φ Nc + sin φ Ns``, shape (n, m).
    G0, Gc, Gs : ndarray, Gc/Gs optional
        Fault channel ``E F_x(φ)``, shape (n, r).
    F0, F1, F2 : ndarray, F1/F2 optional
        ``F(φ)``, shape (r, p).
    sigma, kappa : float
        Law (21)'s ``σ`` and the weight of the proportional term (1 FAFE, 0 AFE).
    phi_output, phidot_output : int or None
        Entries of y with ``φ`` and ``φ̇`` (None when not scheduled).
    """

    C: FloatArray
    Ly: FloatArray
    M: FloatArray
    Py0: FloatArray
    Py1: FloatArray | None
    N0: FloatArray
    Nc: FloatArray | None
    Ns: FloatArray | None
    G0: FloatArray
    Gc: FloatArray | None
    Gs: FloatArray | None
    F0: FloatArray
    F1: FloatArray | None
    F2: FloatArray | None
    sigma: float
    kappa: float
    phi_output: int | None
    phidot_output: int | None

    @property
    def n(self) -> int:
        """Number of states."""
        return int(self.M.shape[0])

    @property
    def p(self) -> int:
        """Number of outputs."""
        return int(self.C.shape[0])

    @property
    def m(self) -> int:
        """Number of inputs."""
        return int(self.N0.shape[1])

    @property
    def r(self) -> int:
        """Number of faults."""
        return int(self.G0.shape[1])


@runtime_checkable
class ObserverDesign(Protocol):
    """A designed observer: anything the online step can run."""

    def online_form(self) -> OnlineForm:
        """The matrices of the online equations (:mod:`coopdiag.observers.online`)."""
        ...
