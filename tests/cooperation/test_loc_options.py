"""Every bad option of a localization solve is an ArgumentError naming the option.

The rule (docs/architecture.md, "Errors"): the wrong type or a value out of range is an
:class:`ArgumentError`; a numeric array of the wrong shape stays a :class:`DimensionError`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from coopdiag.cooperation._loc_options import SolveOptions
from coopdiag.cooperation.localization import LocalizationProblem, localize
from coopdiag.errors import ArgumentError, DimensionError

ANCHORS = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 9.0]])
PAIRS = np.array([[0, 3], [1, 3], [2, 3], [0, 4], [1, 4], [2, 4], [3, 4]])
_NODES = np.vstack([ANCHORS, [[5.0, 3.0], [3.0, 6.0]]])
D = np.linalg.norm(_NODES[PAIRS[:, 0]] - _NODES[PAIRS[:, 1]], axis=1)

BAD_OPTIONS = [
    # the reviewer's (raw TypeError / OverflowError / ValueError, or silently accepted)
    ("tol", "1e-3"), ("tol", None), ("huber_delta", "1"), ("false_alarm", None),
    ("false_alarm", "0.01"), ("cg_rtol", "x"), ("max_iter", 10**30), ("starts", "3"),
    ("seed", "abc"), ("max_iter", True), ("seed", -1), ("seed", 1.5), ("two_phase", "no"),
    ("covariance", "yes"), ("recover", "no"),
    # more of the same kinds
    ("max_iter", 0), ("max_iter", 2.0), ("cg_max_iter", True), ("cg_max_iter", 0),
    ("starts", True), ("starts", -1), ("starts", 1.0), ("seed", True), ("seed", 2**64),
    ("tol", float("nan")), ("tol", 0.0), ("tol", True), ("cg_rtol", 1.0),
    ("huber_delta", -1.0), ("huber_delta", True), ("false_alarm", 0.5),
    ("max_dop", float("inf")), ("max_dop", "3"), ("two_phase", 1), ("recover", None),
    ("covariance", 0), ("method", None), ("method", "newton"), ("loss", 3),
    ("tol", 10**400),
]


@pytest.mark.parametrize(("name", "value"), BAD_OPTIONS,
                         ids=[f"{n}={v!r}"[:40] for n, v in BAD_OPTIONS])
def test_a_bad_solve_option_is_an_argument_error_naming_it(name: str, value: Any) -> None:
    problem = LocalizationProblem(ANCHORS, PAIRS)
    with pytest.raises(ArgumentError, match=rf"^{name}: expected .*received"):
        problem.solve(D, **{name: value})
    with pytest.raises(ArgumentError, match=rf"^{name}: "):
        SolveOptions(**{name: value})


@pytest.mark.parametrize(("name", "value"), [
    ("tol", "1e-3"), ("max_iter", 10**30), ("seed", "abc"), ("recover", "no"),
    ("solver", "fast"), ("solver", None),
])
def test_localize_refuses_the_same_way(name: str, value: Any) -> None:
    with pytest.raises(ArgumentError, match=rf"^{name}: expected"):
        localize(ANCHORS, PAIRS, D, **{name: value})


def test_a_numeric_string_says_to_pass_the_number() -> None:
    with pytest.raises(ArgumentError,
                       match=r"tol: .*'1e-3' \(a str\); pass the number itself, 1e-3"):
        SolveOptions(tol="1e-3")  # type: ignore[arg-type]


@pytest.mark.parametrize("value", ["3", 2.5, -1, 0, True, None])
def test_n_robots_of_the_wrong_type_or_range(value: Any) -> None:
    if value is None:  # None = inferred from the pairs
        assert LocalizationProblem(ANCHORS, PAIRS, value).n_robots == 2
        return
    with pytest.raises(ArgumentError, match=r"^n_robots: expected an integer >= 1"):
        LocalizationProblem(ANCHORS, PAIRS, value)


@pytest.mark.parametrize(("kw", "name"), [
    ({"distances": "abc"}, "distances"), ({"distances": None}, "distances"),
    ({"distances": [None] * 7}, "distances"), ({"distances": D, "x0": "a"}, "x0"),
    ({"distances": D, "x0": [["a", "b"], ["c", "d"]]}, "x0"),
    ({"distances": D + 0.5j}, "distances"),
])
def test_arrays_of_the_wrong_type_are_argument_errors(kw: dict[str, Any], name: str) -> None:
    with pytest.raises(ArgumentError, match=rf"^{name}: expected"):
        localize(ANCHORS, PAIRS, **kw)


@pytest.mark.parametrize(("kw", "name"), [
    ({"distances": D[:-1]}, "distances"), ({"distances": np.ones((2, 3))}, "distances"),
    ({"distances": D, "x0": np.ones((1, 2))}, r"x0 has shape \(1, 2\)"),
    ({"distances": D, "x0": np.ones(4)}, "x0"),
    ({"distances": D, "x0": np.full((2, 2), np.nan)}, "x0"),
    ({"distances": [[1.0, 2.0], [3.0]]}, "distances"),
])
def test_arrays_of_the_wrong_shape_stay_dimension_errors(kw: dict[str, Any], name: str) -> None:
    with pytest.raises(DimensionError, match=rf"^{name}: "):
        localize(ANCHORS, PAIRS, **kw)


def test_good_values_of_every_kind_still_solve() -> None:
    # numpy scalars are numbers, numpy bools are flags
    r = localize(ANCHORS, PAIRS, D, max_iter=np.int64(30), tol=np.float32(1e-9),
                 two_phase=np.bool_(True), recover=False, seed=2**64 - 1)
    np.testing.assert_allclose(r.positions, _NODES[3:], atol=1e-6)
