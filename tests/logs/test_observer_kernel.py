"""The compiled observer loop of the log pipeline against the numpy reference
(:func:`coopdiag.observers.online.step_rk4` / ``observer_outputs``), with restarts."""

from __future__ import annotations

import numpy as np
import pytest

from coopdiag.logs.observers import design_for, run_group
from coopdiag.logs.signals import model_for
from coopdiag.logs.team import TeamConfig
from coopdiag.observers import online


def _reference(design, Psi, Y, U, valid, dt):  # type: ignore[no-untyped-def]
    """The per-step loop the pipeline used before the compiled kernel."""
    T, Rg, p = Y.shape
    Yf = Y.copy()
    for k in range(T):
        bad = ~valid[k]
        Yf[k, bad] = Yf[k - 1, bad] if k else 0.0
    start = valid & ~np.vstack([np.zeros((1, Rg), dtype=bool), valid[:-1]])
    fh = np.full((T, Rg, design.n_faults), np.nan)
    ey = np.full((T, Rg, p), np.nan)
    z, xi = online.initial_state(design, Yf[0])
    for k in range(T):
        if np.any(start[k]):
            z0, xi0 = online.initial_state(design, Yf[k])
            z[start[k]], xi[start[k]] = z0[start[k]], xi0[start[k]]
        _, ey[k], fh[k] = online.observer_outputs(design, Psi, z, xi, Yf[k])
        if k + 1 < T:
            both = valid[k] & valid[k + 1]
            y = np.where(both[:, None], 0.5 * (Yf[k] + Yf[k + 1]), Yf[k])
            z, xi = online.step_rk4(design, Psi, z, xi, y, U[k], dt)
    fh[~valid] = np.nan
    ey[~valid] = np.nan
    return ey, fh


@pytest.mark.parametrize("model", ["omni3", "kinematic-unicycle"])
def test_compiled_loop_matches_the_numpy_steps(model: str) -> None:
    m = model_for(model)
    team = TeamConfig.model_validate({"robots": [{"name": "a", "model": model, "id": 1}]})
    design, Psi = design_for(m, team)
    rng = np.random.default_rng(4)
    T, Rg, dt = 120, 3, 0.02
    t = np.arange(T) * dt
    Y = np.zeros((T, Rg, design.C.shape[0]))
    Y += 0.3 * np.sin(np.outer(t, np.arange(1, Y.shape[2] + 1)))[:, None, :]
    Y += 0.01 * rng.standard_normal(Y.shape)
    U = 0.5 * rng.standard_normal((T, Rg, design.n_faults))
    valid = np.ones((T, Rg), dtype=bool)
    valid[40:47, 1] = False  # a gap: hold, then restart
    valid[:5, 2] = False
    _, ey, fh = run_group(design, Psi, Y, U, valid, dt)
    ey_ref, fh_ref = _reference(design, Psi, Y, U, valid, dt)
    np.testing.assert_allclose(fh, fh_ref, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(ey, ey_ref, rtol=1e-9, atol=1e-10)
    assert np.isnan(fh[42, 1]).all() and np.isfinite(fh[50, 1]).all()


@pytest.mark.parametrize("model", ["omni3", "kinematic-omni"])
def test_agent_tick_and_log_loop_give_the_same_bits(model: str) -> None:
    """The agents' one-robot tick and the log replay's structure-of-arrays loop (the
    engine's pieces) are two forms of one step: the same operations, the same bits."""
    from coopdiag.logs._observer_kernel import observer_tick, run_observers

    m = model_for(model)
    team = TeamConfig.model_validate({"robots": [{"name": "a", "model": model, "id": 1}]})
    design, Psi = design_for(m, team)
    f = design.online_form()
    assert f.Py1 is not None and f.Nc is not None and f.Ns is not None
    assert f.F1 is not None and f.F2 is not None
    assert f.phi_output is not None and f.phidot_output is not None
    rng = np.random.default_rng(11)
    T, R, dt = 80, 4, 0.02
    Y = 0.3 * rng.standard_normal((T, R, f.p))
    Ystep = Y + 0.01 * rng.standard_normal(Y.shape)
    U = 0.5 * rng.standard_normal((T, R, f.r))
    Z0 = 0.1 * rng.standard_normal((T, R, f.n))
    XI0 = 0.1 * rng.standard_normal((T, R, f.r))
    start = np.zeros((T, R), dtype=bool)
    start[0] = True
    start[30, 2] = True  # a restart
    mats = (f.M, f.Ly, f.C, f.Py0, f.Py1, f.N0, f.Nc, f.Ns, f.F0, f.F1, f.F2,
            np.ascontiguousarray(Psi), float(f.sigma), f.phi_output, f.phidot_output)
    XH, EY, FH = np.empty((T, R, f.n)), np.empty((T, R, f.p)), np.empty((T, R, f.r))
    run_observers(Y, Ystep, U, start, Z0, XI0, dt, *mats, XH, EY, FH)
    xh, ey, fh = np.empty(f.n), np.empty(f.p), np.empty(f.r)
    for i in range(R):
        z, xi = np.zeros(f.n), np.zeros(f.r)
        for k in range(T):
            if start[k, i]:
                z, xi = Z0[k, i].copy(), XI0[k, i].copy()
            step = k > 0 and not start[k, i]
            ks = max(k - 1, 0)
            observer_tick(z, xi, Ystep[ks, i], U[ks, i], Y[k, i], step, dt, *mats, xh, ey, fh)
            assert xh.tobytes() == XH[k, i].tobytes()
            assert ey.tobytes() == EY[k, i].tobytes()
            assert fh.tobytes() == FH[k, i].tobytes()
