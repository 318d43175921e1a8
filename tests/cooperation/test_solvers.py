"""The solver table, the shared step/accept rule and the option checks of localization."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from coopdiag.cooperation import solvers
from coopdiag.cooperation._loc_options import SolveOptions
from coopdiag.cooperation.localization import LocalizationProblem
from coopdiag.cooperation.solvers import SOLVERS, Solver, choose, reference
from coopdiag.cooperation.solvers.rule import (
    COST_FTOL,
    LAMBDA_MAX,
    LAMBDA_START_LM,
    accept,
    accept_batch,
)
from coopdiag.errors import ArgumentError

ANCHORS = np.array([[0.0, 0.0], [5.0, 8.0], [10.0, 0.0]])
PAIRS = np.array(
    [[3, 4], [3, 5], [4, 5]] + [[b, 3 + r] for b in range(3) for r in range(3)], dtype=int
)
TRUTH = np.array([[4.0, 1.0], [6.5, 3.0], [2.0, 5.0]])


def _ranges(X: np.ndarray) -> np.ndarray:
    nodes = np.concatenate([np.broadcast_to(ANCHORS, (*X.shape[:-2], 3, 2)), X], axis=-2)
    diff = nodes[..., PAIRS[:, 0], :] - nodes[..., PAIRS[:, 1], :]
    return np.sqrt(np.sum(diff**2, axis=-1))


# ------------------------------------------------------------------ the step/accept rule

# (cn, cost, lam, pred, snorm, xnew, xold, gnorm, gn) -> (ok, cost, lam, done, stop)
RULE_CASES = [
    # accepted Gauss-Newton step, small: converged, cost updated, undamped
    ((1.0, 2.0, 0.0, 1.0, 1e-12, 3.0, 3.0, 1.0, True), (True, 1.0, 0.0, True, True)),
    # accepted, large step: go on; GN damping decays by 10
    ((1.0, 2.0, 1e-3, 1.0, 1.0, 3.0, 3.0, 1.0, True), (True, 1.0, 0.1 * 1e-3, False, False)),
    # rejected GN step: damping from LAMBDA_START_LM, cost kept
    ((3.0, 2.0, 0.0, 1.0, 1.0, 3.0, 3.0, 1.0, True),
     (False, 2.0, LAMBDA_START_LM, False, False)),
    # LM: /10 after a success (floor 1e-12), x10 after a failure
    ((1.0, 2.0, 1e-12, 1.0, 1.0, 3.0, 3.0, 1.0, False), (True, 1.0, 1e-12, False, False)),
    ((3.0, 2.0, 1e-3, 1.0, 1.0, 3.0, 3.0, 1.0, False), (False, 2.0, 10 * 1e-3, False, False)),
    # damping past LAMBDA_MAX: stop, not converged
    ((3.0, 2.0, LAMBDA_MAX, 1.0, 1.0, 3.0, 3.0, 1.0, False),
     (False, 2.0, 10 * LAMBDA_MAX, False, True)),
    # accepted step with a relative cost decrease below COST_FTOL: converged in cost
    ((2.0 * (1 - 0.5 * COST_FTOL), 2.0, 0.0, 1.0, 1.0, 3.0, 3.0, 1.0, True),
     (True, 2.0 * (1 - 0.5 * COST_FTOL), 0.0, True, True)),
    # rejected step whose predicted decrease is below rounding: converged
    ((3.0, 2.0, 0.0, 1e-20, 1.0, 3.0, 3.0, 1.0, True),
     (False, 2.0, LAMBDA_START_LM, True, True)),
    # gradient at the floor: converged even when rejected
    ((3.0, 2.0, 0.0, 1.0, 1.0, 3.0, 3.0, 1e-20, True),
     (False, 2.0, LAMBDA_START_LM, True, True)),
    # NaN trial cost: rejected
    ((np.nan, 2.0, 0.0, 1.0, 1.0, 3.0, 3.0, 1.0, True),
     (False, 2.0, LAMBDA_START_LM, False, False)),
    # the step test is relative to ||x|| of the accepted point (not the old one)
    ((1.0, 2.0, 0.0, 1.0, 5e-10, 1.0, 1e3, 1.0, True), (True, 1.0, 0.0, False, False)),
]


@pytest.mark.parametrize(("args", "want"), RULE_CASES)
def test_accept_rule_hand_values(args: tuple, want: tuple) -> None:
    got = accept(*args, 1e-10, 1e-15, 1e-30)
    assert got == want


def test_accept_batch_is_the_scalar_rule_problem_by_problem() -> None:
    rng = np.random.default_rng(4)
    B = 400
    cost = rng.uniform(0.5, 2.0, B)
    cn = cost * rng.choice([0.5, 1.0, 1.0 - 1e-11, 1.5, np.nan], B)
    cols = [cn, cost, rng.choice([0.0, 1e-10, 1e-3, 1e4, 2e15], B), rng.uniform(-1, 1, B),
            10.0 ** rng.uniform(-14, 0, B), rng.uniform(0, 10, B), rng.uniform(0, 10, B),
            10.0 ** rng.uniform(-18, 0, B)]
    for gn in (True, False):
        batch = accept_batch(*cols, gn, 1e-10, 1e-15, 1e-30)
        for b in range(B):
            want = accept(*(float(c[b]) for c in cols), gn, 1e-10, 1e-15, 1e-30)
            assert tuple(x[b] for x in batch) == want


# ------------------------------------------------------------------ the table


@pytest.mark.parametrize(
    ("name", "backend", "robust", "want"),
    [
        ("dense", "numba", False, "dense"),
        ("dense", "numpy", False, "reference"),
        ("dense", "numba", True, "reference"),
        ("sparse", "numba", False, "sparse"),
        ("sparse", "numpy", True, "sparse"),
        ("iterative", "numba", False, "iterative"),
        ("iterative", "numpy", False, "sparse"),
        ("iterative", "numba", True, "sparse"),
    ],
)
def test_choose_follows_the_fallbacks(name: str, backend: str, robust: bool, want: str) -> None:
    s = choose(name, backend, robust)
    assert s.name == want
    assert not (s.compiled and backend == "numpy") and (s.robust or not robust)


def test_every_fallback_chain_ends_in_a_numpy_solver_that_runs_huber() -> None:
    for s in SOLVERS.values():
        end = choose(s.name, "numpy", True)
        assert not end.compiled and end.robust
        assert end.dense == s.dense  # a fallback keeps the problem's structure


def test_a_new_solver_is_one_table_entry(monkeypatch: pytest.MonkeyPatch) -> None:
    # a solver registered in the table is a valid solver= name and runs the passes
    calls: list[int] = []

    def counting(problem, X, Dz, W, run):  # type: ignore[no-untyped-def]
        calls.append(X.shape[0])
        return reference.iterate(problem, X, Dz, W, run)

    monkeypatch.setitem(SOLVERS, "counting", Solver(
        "counting", counting, compiled=False, robust=True, dense=True, public=True,
        fallback=None, workspace="batched-dense"))
    D = _ranges(TRUTH[None]) + np.array([[0.01, -0.02, 0.0, 0.01] * 3])
    new = LocalizationProblem(ANCHORS, PAIRS, solver="counting")
    ref = LocalizationProblem(ANCHORS, PAIRS, solver="dense", backend="numpy")
    a = new.solve(D, np.ones((3, 2)), recover=False)
    b = ref.solve(D, np.ones((3, 2)), recover=False)
    assert a.solver == "counting" and len(calls) == 2  # the two phases
    np.testing.assert_array_equal(a.positions, b.positions)  # the same passes, bit for bit
    with pytest.raises(ArgumentError, match="'counting'"):
        LocalizationProblem(ANCHORS, PAIRS, solver="nope")
    assert "counting" in solvers.public_names()


@pytest.mark.parametrize("name", ["dense", "reference", "sparse", "iterative"])
def test_a_copy_of_a_solver_is_estimated_chunked_and_reported_as_the_original(
    monkeypatch: pytest.MonkeyPatch, name: str
) -> None:
    # the memory model, chunking and CG report come from the table entry, not the name
    # (review 11b F2, F3, F5)
    from coopdiag.cooperation import _loc_limits

    for key in ("copy", name):  # both valid solver= names here
        monkeypatch.setitem(SOLVERS, key, dataclasses.replace(SOLVERS[name], name=key,
                                                              public=True))
    for covariance in (False, True):
        kw = dict(n_ends=270, covariance=covariance)
        assert _loc_limits.estimate_solve_bytes(40, 15, 165, solver="copy", **kw) == \
            _loc_limits.estimate_solve_bytes(40, 15, 165, solver=name, **kw)
    a = LocalizationProblem(ANCHORS, PAIRS, solver="copy")
    b = LocalizationProblem(ANCHORS, PAIRS, solver=name)
    opts = SolveOptions()
    assert _loc_limits.exact_in_chunks(a, opts, False) == _loc_limits.exact_in_chunks(
        b, opts, False)
    D = _ranges(TRUTH[None]) + np.array([[0.01, -0.02, 0.0, 0.01] * 3])
    ra, rb = a.solve(D, np.ones((3, 2))), b.solve(D, np.ones((3, 2)))
    assert (ra.cg_iterations is None) == (rb.cg_iterations is None)
    np.testing.assert_array_equal(ra.positions, rb.positions)


def test_an_entry_without_a_way_to_run_a_pass_is_a_clear_error(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # review 11b F4: was a bare LookupError
    monkeypatch.setitem(SOLVERS, "ls-only", dataclasses.replace(
        SOLVERS["iterative"], name="ls-only", fallback=None, public=True))
    with pytest.raises(ArgumentError, match="cannot run the Huber loss and has no fallback"):
        choose("ls-only", "numba", True)
    with pytest.raises(ArgumentError, match="cannot run backend='numpy'"):
        choose("ls-only", "numpy", False)


def test_a_table_entry_names_a_known_memory_model() -> None:
    with pytest.raises(ArgumentError, match="workspace 'lots'"):
        dataclasses.replace(SOLVERS["dense"], workspace="lots")  # type: ignore[arg-type]


# ------------------------------------------------------------------ options and results


@pytest.mark.parametrize(
    ("field", "value"),
    [("method", "newton"), ("loss", "cauchy"), ("max_iter", 0), ("tol", -1.0),
     ("tol", np.nan), ("cg_rtol", 1.0), ("cg_max_iter", 0), ("huber_delta", 0.0),
     ("false_alarm", 0.5), ("max_dop", 0.0), ("starts", -1), ("starts", True)],
)
def test_options_refuse_bad_values_by_name(field: str, value: object) -> None:
    with pytest.raises(ArgumentError, match=f"^{field}: expected"):
        SolveOptions(**{field: value})  # type: ignore[arg-type]
    prob = LocalizationProblem(ANCHORS, PAIRS)
    with pytest.raises(ArgumentError, match=f"^{field}: expected"):
        prob.solve(_ranges(TRUTH), **{field: value})  # type: ignore[arg-type]


def test_converged_and_trusted_are_derived_from_the_status() -> None:
    D = np.tile(_ranges(TRUTH), (2, 1))
    D[1, [0, 1, 3, 6]] = np.nan  # robot 0 keeps one partner: unlocalizable
    res = LocalizationProblem(ANCHORS, PAIRS).solve(D, TRUTH + 0.1)
    assert res.tolerance_met.all()
    np.testing.assert_array_equal(res.converged, [True, False])
    np.testing.assert_array_equal(res.trusted, res.status == 0)
    assert res.unlocalizable[1, 0] and not res.trusted[1, 0]
    names = {f.name for f in dataclasses.fields(res)}
    assert "converged" not in names and "trusted" not in names
