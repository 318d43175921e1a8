"""Benchmark: the team engine per robot-step, against a per-robot Python loop.

Run: ``.venv/bin/python benchmarks/bench_engine.py`` (``--quick`` for a smoke run).

Three ways to run the same 100-robot team (:func:`coopdiag.team_scenario`, 10 Hz ranging,
dt = 0.01 s), measured in this process one after the other:

1. ``simulate(engine="numba")`` — the compiled kernel (robots looped inside) between two
   localization events;
2. ``simulate(engine="numpy")`` — the reference path (numpy vectorized over the robots);
3. **the straightforward baseline**, written here: for each step, for each robot, the
   robot's outputs, ``coopdiag.observers.observer_outputs`` (x_hat, e_y, f_hat), the
   residual filter, the controller (``coopdiag.simulation.computed_torque`` on that robot),
   a numpy RK4 step of the plant (``model.f``) and of the observer
   (``coopdiag.observers.observer_rhs``) for that robot alone; the same localization calls
   (the engine's ``_localize_step``) at the same instants, the same inputs and random
   draws. Its final states are compared with the engine's (the printed max difference
   shows it does the same math).

Per robot-step = marginal wall time: each path runs a short and a twice longer run (the
fastest of 3 each, 1 with ``--quick``) and ``(wall(long) - wall(short)) / (robots x extra
steps)`` is reported, so the fixed set-up (pairs, localization problem, arrays) cancels;
localization is included in every path (the same calls), "no loc." subtracts the
localization time measured in each path.
The one-time costs (observer design, numba load, first solve) are excluded everywhere.
Also printed: the paper scenario (3 robots, 100 s) wall time (target: under 2 s).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from coopdiag import Scenario, simulate, team_scenario
from coopdiag.observers import observer_outputs, observer_rhs
from coopdiag.simulation import _inputs, _ranging
from coopdiag.simulation._numpy_path import initialize
from coopdiag.simulation._setup import prepare
from coopdiag.simulation._state import TeamState
from coopdiag.simulation.controllers import computed_torque, tracking_error
from coopdiag.simulation.options import EngineOptions


def python_loop(scn: Scenario, seed: int) -> tuple[np.ndarray, float, float]:
    """The per-robot Python loop; returns (final state (R, 6), wall s, localization s)."""
    S = prepare(scn)
    opts = EngineOptions()
    tm, pl, om, cp = S.timing, S.plant, S.outputs, S.control
    if S.latency_steps:
        raise SystemExit("the baseline handles latency = 0 only")
    t_start = time.perf_counter()
    rng = np.random.default_rng(seed)
    R, n, r, N, dt = S.R, S.n, S.r, S.N, S.dt
    half = 0.5 * dt
    carry: dict[str, Any] = {}
    block_len = max(S.ranging_every, opts.block_values // max(R * n, 1))
    blk = _inputs.make_block(scn, S, 0, min(N + 1, max(1, block_len)), rng, carry)
    x = np.array([rc.initial_state if rc.initial_state is not None else blk.ref_x[0, i]
                  for i, rc in enumerate(scn.robots)], dtype=np.float64)
    rg = _ranging.setup_ranging(scn, x, opts)  # the engine's own ranging set-up
    fix_gain = scn.ranging.fix_gain
    st = TeamState.initial(x, S.p, r)
    z, xi, y = st.z, st.xi, st.y
    pos_cols = np.flatnonzero(om.out_pos_axis >= 0)
    pos_ax = om.out_pos_axis[pos_cols]
    loc_cols = np.flatnonzero(om.out_pos_axis < 0)
    t_loc = 0.0
    one_time = 0.0
    for k in range(N + 1):
        if k % S.ranging_every == 0:
            k_next = min(k + S.ranging_every, N + 1)
            if k_next > blk.ke:  # a new block of inputs where the engine starts one
                blk = _inputs.make_block(scn, S, k, min(N + 1, max(k_next, k + block_len)),
                                      rng, carry)
            t0 = time.perf_counter()
            pos, ok, _ = _ranging.localize_step(scn, rg, x[:, :2].copy(), k * dt, rng)
            pred = st.fix[ok] + st.odo[ok] - st.odo_fix[ok]
            st.fix[ok] = pred + fix_gain * (pos[ok] - pred)
            st.odo_fix[ok] = st.odo[ok]
            if k == 0:
                one_time += time.perf_counter() - t0
                initialize(S, st, blk.noise)
            else:
                t_loc += time.perf_counter() - t0
        if k >= N:
            break
        kk = k - blk.kb
        for i in range(R):  # the straightforward loop: one robot at a time
            g = int(S.gid[i])
            model, design, _ = S.groups[g]
            Psi = S.observer.Psi[g]
            y[i, pos_cols] = st.fix[i, pos_ax] + st.odo[i, pos_ax] - st.odo_fix[i, pos_ax]
            if k % tm.sensor_every == 0:
                jn = k // tm.sensor_every - blk.j0
                y[i, loc_cols] = x[i, om.out_state[loc_cols]] + blk.noise[jn, i, loc_cols]
            yi = y[i : i + 1]
            xh, ey, fh = observer_outputs(design, Psi, z[i : i + 1], xi[i : i + 1], yi)
            st.resid[i] += tm.alpha * (float(np.linalg.norm(ey)) - st.resid[i])
            if k % tm.control_every == 0:
                t_ctrl = tm.control_every * dt
                xfb = yi.copy() if cp.feedback_y else xh
                u = computed_torque(
                    xfb, blk.ref_x[kk, i : i + 1], blk.ref_a[kk, i : i + 1],
                    st.integ[i : i + 1], S.gains, pl.A0[g][None], pl.A1[g][None],
                    pl.B0[g][None], pl.Bc[g][None], pl.Bs[g][None], pl.phi_i, pl.phidot_i,
                    0.5 * t_ctrl, cp.wrap_heading, cp.lookahead)
                if scn.control.fault_tolerant:
                    u = u - fh
                u = np.clip(u, -cp.u_max, cp.u_max)
                st.uh[i] = u[0]
                e_p = tracking_error(blk.ref_x[kk, i : i + 1], xfb, cp.wrap_heading,
                                     cp.lookahead)
                st.integ[i] += e_p[0] * t_ctrl
            else:
                u = st.uh[i : i + 1].copy()
            f0, fm, f1 = (blk.fault_half[2 * kk + j, i : i + 1] for j in range(3))
            d0, dm, d1 = (blk.dist_half[2 * kk + j, i : i + 1] for j in range(3))
            Dx = pl.Dx[g]
            xs = x[i : i + 1]

            def plant(xx: np.ndarray, ff: np.ndarray, dd: np.ndarray) -> np.ndarray:
                return model.f(xx, u + ff) + dd @ Dx.T  # noqa: B023

            k1 = plant(xs, f0, d0)
            k2 = plant(xs + half * k1, fm, dm)
            k3 = plant(xs + half * k2, fm, dm)
            k4 = plant(xs + dt * k3, f1, d1)
            zs, xis = z[i : i + 1], xi[i : i + 1]
            a1, b1, _, _ = observer_rhs(design, Psi, zs, xis, yi, u)
            a2, b2, _, _ = observer_rhs(design, Psi, zs + half * a1, xis + half * b1, yi, u)
            a3, b3, _, _ = observer_rhs(design, Psi, zs + half * a2, xis + half * b2, yi, u)
            a4, b4, _, _ = observer_rhs(design, Psi, zs + dt * a3, xis + dt * b3, yi, u)
            x[i] += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)[0]
            z[i] += dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)[0]
            xi[i] += dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)[0]
            st.odo[i] += y[i, om.vel_out] * dt
    wall = time.perf_counter() - t_start - one_time
    return x, wall, t_loc


def engine_run(scn: Scenario, seed: int, engine: str) -> tuple[Any, float]:
    """simulate() with its localization time measured (a wrapper around the same call)."""
    spent = [0.0]
    orig = _ranging.localize_step

    def timed(*a: Any, **kw: Any) -> Any:
        t0 = time.perf_counter()
        out = orig(*a, **kw)
        if a[3] > 0.0:  # not the first solve (a one-time cost, excluded)
            spent[0] += time.perf_counter() - t0
        return out

    _ranging.localize_step = timed  # type: ignore[assignment]
    try:
        res = simulate(scn, seed=seed, engine=engine)  # type: ignore[arg-type]
    finally:
        _ranging.localize_step = orig  # type: ignore[assignment]
    return res, spent[0]


def marginal(
    run: Any, durations: tuple[float, float], R: int, dt: float, repeat: int
) -> tuple[float, float, float, float, Any]:
    """Per robot-step cost from two run lengths (the fixed set-up cancels out).

    Each length is run ``repeat`` times and the fastest run kept (the least disturbed by
    other work on the machine). Returns (us/robot-step, us/robot-step without
    localization, wall s and localization s of the longer run, its last output).
    """

    def best(d: float) -> tuple[float, float, Any]:
        return min((run(d) for _ in range(repeat)), key=lambda o: o[0])

    (w1, l1, _), (w2, l2, out) = (best(d) for d in durations)
    steps = R * (round(durations[1] / dt) - round(durations[0] / dt))
    return 1e6 * (w2 - w1) / steps, 1e6 * ((w2 - l2) - (w1 - l1)) / steps, w2, l2, out


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its table; return 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs (smoke run)")
    ap.add_argument("--robots", type=int, default=100)
    args = ap.parse_args(argv)
    R = args.robots
    seed = 0
    eng_d = (0.5, 1.0) if args.quick else (5.0, 10.0)
    base_d = (0.05, 0.1) if args.quick else (0.5, 1.0)
    dt = 0.01
    simulate(team_scenario(R, duration=0.05))  # one-time: design, kernel load, first solve

    def engine(name: str) -> Any:
        def run(d: float) -> tuple[float, float, Any]:
            res, loc = engine_run(team_scenario(R, duration=d, store_every=1), seed, name)
            return res.wall_time_s, loc, res
        return run

    def baseline(d: float) -> tuple[float, float, Any]:
        scn = team_scenario(R, duration=d, store_every=1)
        x, wall, loc = python_loop(scn, seed)
        return wall, loc, (scn, x)

    rep = 1 if args.quick else 3
    rows = {
        "numba engine (simulate)": marginal(engine("numba"), eng_d, R, dt, rep),
        "numpy reference engine": marginal(engine("numpy"), eng_d, R, dt, rep),
        "per-robot Python loop": marginal(baseline, base_d, R, dt, rep),
    }
    scn_b, x_base = rows["per-robot Python loop"][4]
    ref, _ = engine_run(scn_b, seed, "numba")
    diff = float(np.max(np.abs(x_base - ref.state[-1])))
    res = rows["numba engine (simulate)"][4]
    print(f"team of {R} robots (team_scenario), dt = {dt} s, ranging 10 Hz, "
          f"{res.pairs.shape[0]} candidate range pairs; engines: {eng_d[0]:g} s and "
          f"{eng_d[1]:g} s runs, baseline: {base_d[0]:g} s and {base_d[1]:g} s")
    print("per robot-step = (wall(long) - wall(short)) / (robots x extra steps), fastest of "
          f"{rep} runs each: the set-up cancels; 'no loc.' also subtracts the localization "
          "time")
    print(f"{'path':<26}{'wall s':>9}{'loc. s':>9}{'us/robot-step':>15}{'no loc.':>10}")
    for name, (a, b, wall, loc, _) in rows.items():
        print(f"{name:<26}{wall:>9.3f}{loc:>9.3f}{a:>15.2f}{b:>10.2f}")
    nb, npy, py = rows.values()
    print(f"baseline final state vs the numba engine's (same run): max |diff| = {diff:.2e}")
    print(f"ratio per-robot loop / numba engine: {py[0] / nb[0]:.0f}x per robot-step "
          f"(no loc.: {py[1] / nb[1]:.0f}x; README target >= 50x)")
    print(f"ratio numpy engine / numba engine: {npy[0] / nb[0]:.1f}x "
          f"(no loc.: {npy[1] / nb[1]:.1f}x)")

    paper = Scenario.paper()
    if args.quick:
        paper = paper.with_overrides({"simulation.duration": 10.0})
    simulate(paper.with_overrides({"simulation.duration": 0.1}))
    walls = [simulate(paper).wall_time_s for _ in range(3)]
    print(f"paper scenario (3 robots, {paper.simulation.duration:g} s, dt = 0.01 s): wall "
          f"{min(walls):.3f} s best of 3 (median {float(np.median(walls)):.3f} s; README "
          "target < 2 s after the design)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
