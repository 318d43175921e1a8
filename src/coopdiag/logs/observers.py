"""The observers of a recorded team: the UIO + FAFE design of a model (cached), one model's
robots stepped together over the grid (the compiled loop ``_observer_kernel.py``), and where
a robot's diagnosis is armed (used by ``pipeline.py``)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from coopdiag.logs._observer_kernel import run_observers
from coopdiag.logs.team import TeamConfig
from coopdiag.models.robot import RobotModel, model_key
from coopdiag.observers import online
from coopdiag.observers.robot import RobotObserverDesign, design_robot_observer
from coopdiag.simulation.engine import learning_rate

__all__ = ["armed_mask", "design_for", "run_group"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: designs by (model class, model parameters, [observer] table): a design is a pure
#: function of these, and an LMI solve is the slow part of a short log
_DESIGNS: dict[tuple[str, str, str], tuple[RobotObserverDesign, FloatArray]] = {}


def design_for(model: RobotModel, team: TeamConfig) -> tuple[RobotObserverDesign, FloatArray]:
    """The UIO + FAFE design of a model with ``C = C_full`` and its learning rate.

    Parameters
    ----------
    model : RobotModel
    team : TeamConfig
        Its ``[observer]`` table.

    Returns
    -------
    design : RobotObserverDesign
    Psi : ndarray, shape (r, r)
        Cached per model and ``[observer]`` table.
    """
    o = team.observer
    key = (*model_key(model), o.model_dump_json())
    if key in _DESIGNS:
        return _DESIGNS[key]
    # A1 = 0 (the kinematic models, the Unicycle): M, P_y and Xi do not depend on phi_dot,
    # so the a-posteriori check needs no phi_dot grid
    flat = not np.any(model.A_parts()[1])
    design = design_robot_observer(
        model, model.C_full, sigma=o.sigma, mu=o.mu, decay=o.decay,
        poles=None if o.poles is None else np.asarray(o.poles, dtype=np.float64),
        n_phi=o.n_phi, phidot_max=o.phidot_max, verify_n_phidot=1 if flat else 11,
    )
    _DESIGNS[key] = (design, learning_rate(design, o))
    return _DESIGNS[key]


def run_group(
    design: RobotObserverDesign, Psi: FloatArray, Y: FloatArray, U: FloatArray,
    valid: BoolArray, dt: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Step the observers of one model's robots over the grid.

    Returns x_hat (T, Rg, n), e_y (T, Rg, p), f_hat (T, Rg, r), NaN where not valid.
    """
    T, Rg, p = Y.shape
    # invalid samples: hold the last valid value (discarded; the observer restarts after)
    Uf = np.where(np.isfinite(U), U, 0.0)
    # index of the last valid sample at or before k (0 with a zero output before any)
    last = np.maximum.accumulate(np.where(valid, np.arange(T)[:, None], -1), axis=0)
    Yf = np.where((last >= 0)[..., None],
                  np.take_along_axis(Y, np.maximum(last, 0)[..., None], axis=0), 0.0)
    Yf = np.where(np.isfinite(Yf), Yf, 0.0)
    start = valid & ~np.vstack([np.zeros((1, Rg), dtype=bool), valid[:-1]])
    start[0] = True  # (the first sample starts every robot, valid or not: as before)
    n, r = design.n_states, design.n_faults
    # measurement held over the step from k: the midpoint where both ends are valid
    both = valid[:-1] & valid[1:]
    Ystep = Yf.copy()
    Ystep[:-1] = np.where(both[..., None], 0.5 * (Yf[:-1] + Yf[1:]), Yf[:-1])
    Z0 = np.zeros((T, Rg, n))
    XI0 = np.zeros((T, Rg, r))
    ks, is_ = np.nonzero(start)
    if ks.size:  # the restart states, all at once
        z0, xi0 = online.initial_state(design, Yf[ks, is_])
        Z0[ks, is_], XI0[ks, is_] = z0, xi0
    xh = np.empty((T, Rg, n))
    ey = np.empty((T, Rg, p))
    fh = np.empty((T, Rg, r))
    d = design
    run_observers(
        np.ascontiguousarray(Yf), Ystep, np.ascontiguousarray(Uf, dtype=np.float64), start,
        Z0, XI0, float(dt), d.M, d.Ly, d.C, d.Py0, d.Py1, d.EB0, d.EBc, d.EBs, d.F0, d.F1,
        d.F2, np.ascontiguousarray(Psi, dtype=np.float64), float(d.sigma),
        int(d.phi_output), int(d.phidot_output), xh, ey, fh)
    for arr in (xh, ey, fh):
        arr[~valid] = np.nan
    return xh, ey, fh


def armed_mask(valid: BoolArray, time: FloatArray, startup: float) -> BoolArray:
    """Valid and at least ``startup`` seconds after the start of its valid stretch."""
    T, _ = valid.shape
    prev = np.vstack([np.zeros((1, valid.shape[1]), dtype=bool), valid[:-1]])
    # index of the start of the stretch holding k (a running max of the start indices)
    first = np.maximum.accumulate(np.where(valid & ~prev, np.arange(T)[:, None], 0), axis=0)
    since = time[:, None] - time[first]
    out: BoolArray = valid & (since >= startup - 1e-9)
    return out
