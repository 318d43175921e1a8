"""Rank decisions after a diagonal change of state units (review 11a F5, docs/paper-notes.md O8).

Truth by construction: ``A = [[A11, 0], [A21, A22]]``, ``C = [C1, 0]`` with ``(A11, C1)``
generic (observable) and ``eig(A22)`` in [1, 3], away from ``eig(A11)`` near -2, so the
observable dimension is exactly r; then ``x' = P diag(d) x`` with ``max d / min d`` in
1e5..1e12 (a permutation P; a diagonal similarity rounds each entry relatively only, so
the rank stays well defined). Of the 80 cases here, 24 get a wrong unbalanced rank; before
the fix 9 of those came back with ``reliable=True`` and no warning, now all 24 are flagged.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.linalg

import coopdiag as cd


def known_system(
    seed: int, n: int, r: int, p: int, spread: float
) -> tuple[np.ndarray, np.ndarray]:
    """Known (A, C) of observable dimension r in state units of ratio ``spread``."""
    rng = np.random.default_rng(seed)
    A11 = rng.normal(size=(r, r)) - 2.0 * np.eye(r)
    A22 = np.diag(rng.uniform(1.0, 3.0, n - r)) + 0.3 * np.triu(rng.normal(size=(n - r, n - r)), 1)
    A = np.block([[A11, np.zeros((r, n - r))], [rng.normal(size=(n - r, r)), A22]])
    C = np.hstack([rng.normal(size=(p, r)), np.zeros((p, n - r))])
    e = rng.uniform(-0.5, 0.5, n)
    e = (e - e.min()) / (e.max() - e.min()) - 0.5
    d = spread**e  # max d / min d = spread exactly (up to rounding)
    T = np.eye(n)[rng.permutation(n)] * d[None, :]  # x' = P diag(d) x
    Ti = np.linalg.inv(T)
    return T @ A @ Ti, C @ Ti


def _cases(count: int) -> list[tuple[int, int, int, int, float]]:
    rng = np.random.default_rng(2026)
    out = []
    for seed in range(count):
        n = int(rng.integers(3, 10))
        out.append((seed, n, int(rng.integers(1, n + 1)), int(rng.integers(1, 3)),
                    float(10.0 ** rng.uniform(5.0, 12.0))))
    return out


CASES = _cases(80)


def _quiet(f, *args, **kw):  # type: ignore[no-untyped-def]
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        out = f(*args, **kw)
    return out, [str(x.message) for x in w if issubclass(x.category, cd.ObservabilityWarning)]


@pytest.mark.parametrize("balance", [False, True])
def test_no_silent_wrong_rank_under_state_units(balance: bool) -> None:
    """Rank right, or reliable=False with a warning, for unit ratios 1e5..1e12."""
    flagged_units = 0
    wrong = 0
    for seed, n, r, p, spread in CASES:
        A, C = known_system(seed, n, r, p, spread)
        rep, msgs = _quiet(cd.observability, A, C, balance=balance)
        wrong += rep.rank != r
        assert rep.rank == r or not rep.reliable, (seed, n, r, rep.rank, spread)
        if not rep.reliable:
            assert rep.warning and any(rep.warning in m for m in msgs)
        flagged_units += "depends on the state units" in rep.warning
    if balance:
        assert flagged_units == 0  # the cross-check is the unbalanced decision's
    else:
        # the family does exercise the defect: unbalanced ranks go wrong here
        assert wrong >= 5 and flagged_units >= wrong - 1


def test_unit_flag_iff_balanced_rank_differs_and_names_both() -> None:
    for seed, n, r, p, spread in CASES:
        A, C = known_system(seed, n, r, p, spread)
        u, _ = _quiet(cd.observability, A, C)
        b, _ = _quiet(cd.observability, A, C, balance=True)
        flagged = "depends on the state units" in u.warning
        assert flagged == (u.rank != b.rank), (seed, u.rank, b.rank)
        if flagged:
            assert not u.reliable and "NOT RELIABLE" in str(u)
            assert f"(observable dimension {b.rank} of {n}, here {u.rank})" in u.warning
            if u.n_components == 1:
                assert (f"observable dimension {u.rank} in the given coordinates and "
                        f"{b.rank} in balanced ones") in u.warning


def test_kalman_and_pbh_agree_and_warn() -> None:
    """kalman_decomposition carries the same rank and report; PBH agrees or warns."""
    for seed, n, r, p, spread in CASES[:40]:
        A, C = known_system(seed, n, r, p, spread)
        rep, _ = _quiet(cd.observability, A, C)
        kd, kmsgs = _quiet(cd.kalman_decomposition, A, np.ones((n, 1)), C)
        assert kd.n_observable == rep.rank
        assert kd.report.reliable == rep.reliable and kd.report.warning == rep.warning
        assert (rep.warning != "") == any(rep.warning in m for m in kmsgs)
        modes, pmsgs = _quiet(cd.pbh_unobservable_modes, A, C)
        assert len(modes) == n - rep.rank or pmsgs, (seed, len(modes), n - rep.rank)
        if "depends on the state units" in rep.warning:
            assert any("depends on the state units" in m for m in pmsgs)


def test_team_with_one_badly_scaled_member() -> None:
    """A team: the flag names the component; balance=True's total is in the warning."""
    well = [known_system(100 + i, 5, 3, 1, 1.0) for i in range(4)]
    bad: tuple[np.ndarray, np.ndarray] | None = None
    for seed, n, r, p, spread in CASES:
        A, C = known_system(seed, n, r, p, spread)
        u, _ = _quiet(cd.observability, A, C)
        b, _ = _quiet(cd.observability, A, C, balance=True)
        if u.rank != r and b.rank == r and b.reliable:
            bad, n_bad, r_bad, r_u = (A, C), n, r, u.rank
            break
    assert bad is not None
    members = [*well[:2], bad, *well[2:]]
    A = scipy.linalg.block_diag(*(m[0] for m in members))
    C = scipy.linalg.block_diag(*(m[1] for m in members))
    rep, msgs = _quiet(cd.observability, A, C)
    truth = 4 * 3 + r_bad
    assert rep.n_components == 5 and rep.rank == 4 * 3 + r_u and not rep.reliable
    assert "in 1 of 5 components (first: the one of state 10" in rep.warning
    assert f"(observable dimension {truth} of {20 + n_bad}, here {rep.rank})" in rep.warning
    assert msgs
    bal, _ = _quiet(cd.observability, A, C, balance=True)
    assert bal.rank == truth


def test_explicit_tol_and_uniform_units_are_not_cross_checked() -> None:
    """A caller's absolute tol is the caller's decision; well-scaled members are not flagged."""
    seed, n, r, p, spread = next(c for c in CASES if c[4] > 1e10)
    A, C = known_system(seed, n, r, p, spread)
    rep, _ = _quiet(cd.observability, A, C, tol=1e-300)
    assert "depends on the state units" not in rep.warning
    team = cd.LargeScaleSystem.from_team([cd.Omni3()] * 3, outputs="paper", phidot=0.0)
    rep, msgs = _quiet(cd.global_observability, team)
    assert rep.rank == 12 and rep.reliable and not msgs
