"""The chunked kernel: patterns, chunks, the per-lane solve, a robot's bits in any chunk."""

import numpy as np
import pytest

from coopdiag.simulation import _inputs, team_scenario
from coopdiag.simulation._kernels import chunks, run_steps, run_steps_parallel
from coopdiag.simulation._numpy_path import initialize
from coopdiag.simulation._setup import prepare
from coopdiag.simulation._soa import pattern
from coopdiag.simulation._soa_control import solve_small
from coopdiag.simulation._state import Block, Series, TeamState


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pattern_lists_the_nonzeros_of_any_matrix_row_by_row(seed):
    rng = np.random.default_rng(seed)
    mats = [np.where(rng.random((3, 5, 4)) < 0.3, rng.normal(size=(3, 5, 4)), 0.0)
            for _ in range(3)]
    ptr, col = pattern(*mats)
    nz = (mats[0] != 0) | (mats[1] != 0) | (mats[2] != 0)
    for g in range(3):
        for i in range(5):
            np.testing.assert_array_equal(col[g, ptr[g, i]:ptr[g, i + 1]],
                                          np.flatnonzero(nz[g, i]))


@pytest.mark.parametrize(("R", "lanes"), [(1, 8), (37, 8), (64, 64), (130, 16)])
def test_chunks_hold_each_robot_once_and_one_model_each(R, lanes):
    gid = np.random.default_rng(R).integers(0, 3, R).astype(np.int64)
    order, starts = chunks(gid, lanes)
    np.testing.assert_array_equal(np.sort(order), np.arange(R))
    sizes = np.diff(starts)
    assert starts[0] == 0 and starts[-1] == R and (sizes >= 1).all() and (sizes <= lanes).all()
    for c in range(len(sizes)):
        assert len(set(gid[order[starts[c]:starts[c + 1]]].tolist())) == 1


def test_the_per_lane_solve_pivots_per_lane():
    # lanes whose largest first-column entry sits in different rows (a different pivot
    # per lane), one needing no swap at all; truth: numpy's LU solve
    rng = np.random.default_rng(3)
    L = 7
    A = rng.normal(size=(L, 3, 3))
    A[0, :, 0] = [5.0, 0.1, 0.2]
    A[1, :, 0] = [0.1, 5.0, 0.2]
    A[2, :, 0] = [0.1, 0.2, 5.0]
    v = rng.normal(size=(L, 3))
    truth = np.linalg.solve(A, v[:, :, None])[:, :, 0]
    As = np.ascontiguousarray(A.transpose(1, 2, 0))
    vs = np.ascontiguousarray(v.T)
    out = np.empty((3, L))
    solve_small(As, vs, out, np.empty(L), np.empty(L, dtype=np.int64))
    np.testing.assert_allclose(out.T, truth, rtol=1e-12, atol=1e-12)


def _team():
    # two model groups (robots 5 and 20 with the paper coefficients), chunks of
    # different lengths, sensor and disturbance noise
    return team_scenario(37, duration=0.2, store_every=1, overrides={
        "robots.5.coefficients": "paper", "robots.20.coefficients": "paper",
        "disturbance.noise_std": 0.3})


def _subset(blk, st, ser, idx):
    b = Block(blk.kb, blk.ke, blk.j0, *(np.ascontiguousarray(a[:, idx]) for a in blk[3:]))
    s = TeamState(*(np.ascontiguousarray(a[idx]) for a in st))
    o = Series(*(np.ascontiguousarray(a[:, idx]) for a in ser))
    return b, s, o


@pytest.mark.parametrize("kernel", [run_steps, run_steps_parallel])
def test_a_robot_gets_the_same_bits_alone_as_in_its_chunk(kernel):
    # the lanes of a chunk are independent: each robot's numbers (series and state) are
    # those of a team of that robot alone, whatever its chunk, group or position
    scn = _team()
    S = prepare(scn)
    assert sorted(set(S.gid.tolist())) == [0, 1]
    N = scn.n_steps
    blk = _inputs.make_block(scn, S, 0, N + 1, np.random.default_rng(5), {})
    st = TeamState.initial(np.ascontiguousarray(blk.ref_x[0]).copy(), S.p, S.r)
    initialize(S, st, blk.noise)
    ser = Series.empty(N + 1, S.R, S.n, S.p, S.r)
    args = (S.timing, S.plant, S.observer, S.outputs, S.control)
    alone = {}
    for i in (0, 5, 20, 36):
        b1, s1, o1 = _subset(blk, st, ser, [i])
        assert run_steps(0, N + 1, *args, S.gid[[i]], b1, s1, o1) == -1
        alone[i] = (s1, o1)
    assert kernel(0, N + 1, *args, S.gid, blk, st, ser) == -1
    for i, (s1, o1) in alone.items():
        for name, a, b in zip(TeamState._fields, st, s1, strict=True):
            np.testing.assert_array_equal(a[[i]], b, err_msg=f"robot {i} {name}")
        for name, a, b in zip(Series._fields, ser, o1, strict=True):
            np.testing.assert_array_equal(a[:, [i]], b, err_msg=f"robot {i} {name}")
