"""LargeScaleSystem: partition (2)-(3), interaction blocks, team stacking, observability."""

from __future__ import annotations

import numpy as np
import pytest

import coopdiag as cd

NS, MS, PS = (2, 3, 1), (1, 2, 1), (1, 1, 2)


def _coupled(seed: int = 0) -> cd.LargeScaleSystem:
    rng = np.random.default_rng(seed)
    n, m, p = sum(NS), sum(MS), sum(PS)
    return cd.LargeScaleSystem(
        rng.normal(size=(n, n)), rng.normal(size=(n, m)), rng.normal(size=(p, n)), NS, MS, PS
    )


def _idx(sizes: tuple[int, ...], i: int) -> list[int]:
    start = sum(sizes[:i])
    return list(range(start, start + sizes[i]))


def test_blocks_of_a_coupled_system_are_recovered() -> None:
    lss = _coupled()
    assert lss.n_subsystems == 3
    assert not lss.is_decoupled
    for i in range(3):
        xi, ui, yi = _idx(NS, i), _idx(MS, i), _idx(PS, i)
        sub = lss.subsystem(i)
        np.testing.assert_array_equal(sub.A, lss.A[np.ix_(xi, xi)])
        np.testing.assert_array_equal(sub.B, lss.B[np.ix_(xi, ui)])
        np.testing.assert_array_equal(sub.C, lss.C[np.ix_(yi, xi)])
        for j in range(3):
            if i == j:
                continue
            xj, uj = _idx(NS, j), _idx(MS, j)
            Aij, Bij = lss.interaction(i, j)
            np.testing.assert_array_equal(Aij, lss.A[np.ix_(xi, xj)])
            np.testing.assert_array_equal(Bij, lss.B[np.ix_(xi, uj)])
            np.testing.assert_array_equal(lss.output_coupling(i, j), lss.C[np.ix_(yi, xj)])


def test_subsystem_equation_3_reassembles_the_global_model() -> None:
    # x_i' = A_ii x_i + B_ii u_i + sum_j (A_ij x_j + B_ij u_j) equals the rows of A X + B U
    lss = _coupled(1)
    rng = np.random.default_rng(2)
    X, U = rng.normal(size=sum(NS)), rng.normal(size=sum(MS))
    Xdot = lss.A @ X + lss.B @ U
    for i in range(3):
        s = lss.subsystem(i)
        xi = X[_idx(NS, i)]
        acc = s.A @ xi + s.B @ U[_idx(MS, i)]
        for j in range(3):
            if j != i:
                Aij, Bij = lss.interaction(i, j)
                acc = acc + Aij @ X[_idx(NS, j)] + Bij @ U[_idx(MS, j)]
        np.testing.assert_allclose(acc, Xdot[_idx(NS, i)], atol=1e-12)


@pytest.mark.parametrize(
    ("sizes", "match"),
    [
        (((2, 3), MS, PS), "same length"),
        (((2, 3, 2), MS, PS), "sum of state_sizes"),
        ((NS, (1, 2, 2), PS), "sum of input_sizes"),
        ((NS, MS, (1, 1, 1)), "sum of output_sizes"),
        (((2, 0, 4), MS, PS), r"state_sizes\[1\]"),
        (((2, -3, 7), MS, PS), r"state_sizes\[1\]"),
        (((2, 3.0, 1), MS, PS), r"state_sizes\[1\]"),
        (((), MS, PS), "at least one"),
        (("abc", MS, PS), "sequence"),
    ],
)
def test_partition_errors(sizes: tuple[object, object, object], match: str) -> None:
    lss = _coupled()
    with pytest.raises(cd.DimensionError, match=match):
        cd.LargeScaleSystem(lss.A, lss.B, lss.C, *sizes)  # type: ignore[arg-type]


def test_index_errors() -> None:
    lss = _coupled()
    with pytest.raises(cd.DimensionError, match=r"0\.\.2"):
        lss.subsystem(3)
    with pytest.raises(cd.DimensionError, match="different subsystems"):
        lss.interaction(1, 1)
    with pytest.raises(cd.DimensionError, match="integer"):
        lss.subsystem(1.0)  # type: ignore[arg-type]


@pytest.mark.parametrize("which", ["physical", "paper"])
def test_team_of_three_robots(which: str) -> None:
    robots = [cd.Omni3(which) for _ in range(3)]  # type: ignore[arg-type]
    lss = cd.LargeScaleSystem.from_team(robots, phi=[0.0, 1.0, 2.0], phidot=[0.1, -0.5, 1.5])
    assert lss.state_sizes == (6, 6, 6)
    assert lss.input_sizes == (3, 3, 3)
    assert lss.output_sizes == (3, 3, 3)
    assert lss.is_decoupled
    assert [r.rank for r in cd.local_observability(lss)] == [4, 4, 4]
    assert all(r.n == 6 for r in cd.local_observability(lss))
    glob = cd.global_observability(lss)
    assert (glob.rank, glob.n) == (12, 18)
    np.testing.assert_allclose(glob.unobservable_modes, np.zeros(6), atol=1e-12)
    np.testing.assert_array_equal(lss.subsystem(2).A, robots[2].A(1.5))
    np.testing.assert_array_equal(lss.subsystem(1).B, robots[1].B(1.0))
    full = cd.global_observability(cd.LargeScaleSystem.from_team(robots, outputs="full"))
    assert full.rank == 18


def test_from_team_mixes_models_and_robots() -> None:
    mdl = cd.LinearModel([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]])
    lss = cd.LargeScaleSystem.from_team([mdl, cd.Unicycle()])
    assert lss.state_sizes == (2, 6)
    assert lss.input_sizes == (1, 2)
    assert [r.rank for r in cd.local_observability(lss)] == [2, 4]
    assert cd.global_observability(lss).rank == 6


def test_from_team_errors() -> None:
    with pytest.raises(cd.DimensionError, match="at least one"):
        cd.LargeScaleSystem.from_team([])
    with pytest.raises(cd.DimensionError, match=r"models\[1\]"):
        cd.LargeScaleSystem.from_team([cd.Omni3(), np.eye(3)])
    with pytest.raises(cd.DimensionError, match="one value per member"):
        cd.LargeScaleSystem.from_team([cd.Omni3(), cd.Omni3()], phi=[0.0, 1.0, 2.0])
    disc = cd.LinearModel(np.eye(2), np.ones((2, 1)), np.ones((1, 2)), dt=0.1)
    with pytest.raises(cd.DimensionError, match="continuous-time"):
        cd.LargeScaleSystem.from_team([disc])


@pytest.mark.parametrize("k", [1, 2, 8, 10, 100])
@pytest.mark.parametrize(("outputs", "per_robot"), [("paper", 4), ("full", 6)])
def test_global_observability_of_teams_is_exact(k: int, outputs: str, per_robot: int) -> None:
    # truth per robot (hand, section 5.1): 4 of 6 with the paper's outputs, 6 with C = I6
    lss = cd.LargeScaleSystem.from_team([cd.Omni3() for _ in range(k)], outputs=outputs)  # type: ignore[arg-type]
    rep = cd.global_observability(lss)
    assert (rep.rank, rep.n) == (per_robot * k, 6 * k)
    assert rep.n_components >= k  # decided member by member (or finer)
    np.testing.assert_allclose(rep.unobservable_modes, 0.0, atol=1e-12)
    assert rep.unobservable_subspace.shape == (6 * k, (6 - per_robot) * k)


def _ranging_chain(k: int, absolute: bool) -> cd.LargeScaleSystem:
    """k robots with the paper's outputs, robot i also measuring p_i - p_(i+1).

    Relative positions tie the robots' positions together: only the common translation
    (2 states) stays unobservable; one absolute position fix (robot 0) removes it too.
    """
    robot = cd.Omni3()
    base = cd.LargeScaleSystem.from_team([robot] * k, phidot=0.3)
    rows: list[np.ndarray] = []
    sizes: list[int] = []
    for i in range(k):
        block = [base.C[3 * i : 3 * i + 3]]
        if i + 1 < k:
            rel = np.zeros((2, 6 * k))
            rel[0, 6 * i], rel[1, 6 * i + 1] = 1.0, 1.0
            rel[0, 6 * (i + 1)], rel[1, 6 * (i + 1) + 1] = -1.0, -1.0
            block.append(rel)
        if absolute and i == 0:
            fix = np.zeros((2, 6 * k))
            fix[0, 0], fix[1, 1] = 1.0, 1.0
            block.append(fix)
        rows.append(np.vstack(block))
        sizes.append(rows[-1].shape[0])
    return cd.LargeScaleSystem(base.A, base.B, np.vstack(rows), base.state_sizes,
                               base.input_sizes, tuple(sizes))


@pytest.mark.parametrize("k", [2, 5, 50])
def test_global_observability_with_relative_positions(k: int) -> None:
    rel = cd.global_observability(_ranging_chain(k, absolute=False))
    assert (rel.rank, rel.n) == (6 * k - 2, 6 * k)
    N = rel.unobservable_subspace  # the common translation of all positions
    t = np.zeros((6 * k, 2))
    t[0::6, 0] = t[1::6, 1] = 1.0 / np.sqrt(k)
    np.testing.assert_allclose(N @ N.T, t @ t.T, atol=1e-10)
    fixed = cd.global_observability(_ranging_chain(k, absolute=True))
    assert fixed.rank == 6 * k and fixed.observable
