"""Property tests of the validators: bad input -> DimensionError, never a wrong answer."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from coopdiag._validation import (
    as_matrix,
    as_vector,
    check_choice,
    check_finite,
    check_flag,
    check_int,
    check_number,
    check_seed,
    svd_rank,
)
from coopdiag.errors import ArgumentError, DimensionError

FINITE = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
SETTINGS = settings(max_examples=50, deadline=None)


def matrices(min_side: int = 1, max_side: int = 6) -> st.SearchStrategy[np.ndarray]:
    return hnp.arrays(
        np.float64, hnp.array_shapes(min_dims=2, max_dims=2, min_side=min_side, max_side=max_side),
        elements=FINITE,
    )


# ---------------------------------------------------------------------- valid input
@SETTINGS
@given(a=matrices())
def test_valid_matrix_round_trips(a: np.ndarray) -> None:
    out = as_matrix(a, "a", rows=a.shape[0], cols=a.shape[1])
    np.testing.assert_array_equal(out, a)
    assert out.dtype == np.float64
    assert not np.shares_memory(out, a)
    out2 = as_matrix(a.tolist(), "a")
    np.testing.assert_array_equal(out2, a)


@SETTINGS
@given(v=hnp.arrays(np.float64, st.integers(1, 8), elements=FINITE))
def test_valid_vector_round_trips(v: np.ndarray) -> None:
    np.testing.assert_array_equal(as_vector(v, "v", size=v.size), v)


def test_integer_input_becomes_float() -> None:
    out = as_matrix([[1, 2], [3, 4]], "a")
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, [[1.0, 2.0], [3.0, 4.0]])
    assert as_vector(3, "v", size=1).tolist() == [3.0]


# ---------------------------------------------------------------------- non-finite
@SETTINGS
@given(a=matrices(), data=st.data())
def test_nan_or_inf_anywhere_is_rejected(a: np.ndarray, data: st.DataObject) -> None:
    i = data.draw(st.integers(0, a.shape[0] - 1))
    j = data.draw(st.integers(0, a.shape[1] - 1))
    bad = data.draw(st.sampled_from([np.nan, np.inf, -np.inf]))
    a = a.copy()
    a[i, j] = bad
    with pytest.raises(DimensionError, match=rf"index \({i}, {j}\)"):
        as_matrix(a, "a")
    with pytest.raises(DimensionError, match="finite"):
        svd_rank(a)
    with pytest.raises(DimensionError, match="finite"):
        check_finite(a, "a")
    with pytest.raises(DimensionError, match="finite"):
        as_vector(a[i], "v")
    # explicitly allowed: returned unchanged
    out = as_matrix(a, "a", finite=False)
    assert np.isnan(out[i, j]) if np.isnan(bad) else out[i, j] == bad


# ---------------------------------------------------------------------- shapes
@SETTINGS
@given(
    arr=hnp.arrays(
        np.float64,
        hnp.array_shapes(min_dims=0, max_dims=4, min_side=1, max_side=3),
        elements=FINITE,
    )
)
def test_wrong_ndim_is_rejected(arr: np.ndarray) -> None:
    if arr.ndim == 2:
        as_matrix(arr, "a")
    else:
        with pytest.raises(DimensionError, match="2-D"):
            as_matrix(arr, "a")
    if arr.ndim == 1:
        np.testing.assert_array_equal(as_vector(arr, "v"), arr)
    else:
        with pytest.raises(DimensionError, match="1-D"):
            as_vector(arr, "v")


@SETTINGS
@given(a=matrices(), dr=st.integers(-3, 3), dc=st.integers(-3, 3))
def test_wrong_shape_is_rejected(a: np.ndarray, dr: int, dc: int) -> None:
    assume(dr != 0 or dc != 0)
    rows, cols = a.shape[0] + dr, a.shape[1] + dc
    assume(rows > 0 and cols > 0)
    with pytest.raises(DimensionError, match=r"expected \d+ (rows|columns)"):
        as_matrix(a, "a", rows=rows, cols=cols)


@SETTINGS
@given(a=matrices(min_side=1, max_side=5))
def test_square_required(a: np.ndarray) -> None:
    if a.shape[0] == a.shape[1]:
        assert as_matrix(a, "a", square=True).shape == a.shape
    else:
        with pytest.raises(DimensionError, match="square"):
            as_matrix(a, "a", square=True)


@pytest.mark.parametrize("shape", [(0, 3), (3, 0), (0, 0)])
def test_empty_matrix_is_rejected(shape: tuple[int, int]) -> None:
    with pytest.raises(DimensionError, match="non-empty"):
        as_matrix(np.zeros(shape), "a")


def test_vector_length_and_scalar() -> None:
    with pytest.raises(DimensionError, match="length 3"):
        as_vector([1.0, 2.0], "v", size=3)
    with pytest.raises(DimensionError, match="1-D"):
        as_vector(2.0, "v")  # a scalar only when size == 1


# ---------------------------------------------------------------------- types
# The wrong type is an ArgumentError, the wrong shape a DimensionError (architecture.md).
@SETTINGS
@given(s=st.text(min_size=0, max_size=10))
def test_strings_are_rejected(s: str) -> None:
    with pytest.raises(ArgumentError, match=r"^a: .*string"):
        as_matrix(s, "a")
    with pytest.raises(ArgumentError, match=r"^v: .*string"):
        as_vector(s, "v")
    with pytest.raises(ArgumentError, match=r"^a: .*string"):
        as_matrix(s.encode(), "a")


@pytest.mark.parametrize(
    ("x", "error"),
    [
        ([[1.0, "a"]], ArgumentError),
        ([[1.0, 2.0], [3.0]], DimensionError),  # ragged: a shape problem
        ([[object()]], ArgumentError),
        ({"a": 1}, ArgumentError),
        ([[1.0 + 2.0j]], ArgumentError),
        (None, ArgumentError),
        ([[1.0, None]], ArgumentError),
    ],
    ids=["str-element", "ragged", "object", "dict", "complex-list", "none", "none-element"],
)
def test_non_numeric_is_rejected(x: object, error: type[Exception]) -> None:
    with pytest.raises(error, match=r"^a:"):
        as_matrix(x, "a")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "x",
    [np.array([[1.0 + 2.0j]]), np.array([["1.5"]]), [["1.5", "2"]]],
    ids=["complex-ndarray", "str-ndarray", "numeric-str-list"],
)
def test_string_and_complex_arrays_are_refused(x: object) -> None:
    with pytest.raises(ArgumentError, match=r"^a: expected"):
        as_matrix(x, "a")  # type: ignore[arg-type]


# ---------------------------------------------------------------------- scalar options
@pytest.mark.parametrize(("value", "kw"), [
    (True, {}), (np.bool_(False), {}), ("3", {}), (3.0, {}), (None, {}), ([3], {}),
    (0, {"low": 1}), (11, {"high": 10}), (2**31, {}),
])
def test_check_int_refuses(value: object, kw: dict[str, int]) -> None:
    with pytest.raises(ArgumentError, match=r"^opt: expected an integer.*received"):
        check_int(value, "opt", **kw)


@pytest.mark.parametrize("value", [0, 7, np.int32(3), 2**31 - 1])
def test_check_int_accepts(value: object) -> None:
    assert check_int(value, "opt", low=0) == int(value)  # type: ignore[call-overload]
    assert type(check_int(value, "opt", low=0)) is int


@pytest.mark.parametrize(("value", "kw"), [
    (True, {}), ("0.1", {}), (None, {}), (1j, {}), ([0.1], {}), (float("nan"), {}),
    (float("inf"), {}), (10**400, {}), (0.0, {"low": 0.0, "low_open": True}),
    (1.0, {"high": 1.0, "high_open": True}), (-1e-300, {"low": 0.0}), (2.0, {"high": 1.0}),
])
def test_check_number_refuses(value: object, kw: dict[str, Any]) -> None:
    with pytest.raises(ArgumentError, match=r"^opt: expected a (finite )?number.*received"):
        check_number(value, "opt", **kw)


def test_check_number_bounds_are_in_the_message() -> None:
    with pytest.raises(ArgumentError, match=r"expected a finite number > 0 and < 1, "
                                            r"received 5\.0$"):
        check_number(5.0, "opt", low=0.0, high=1.0, low_open=True, high_open=True)
    with pytest.raises(ArgumentError, match=r"received '1e-3' \(a str\); pass the number"):
        check_number("1e-3", "opt")
    assert check_number(float("inf"), "opt", finite=False) == float("inf")
    assert check_number(np.float32(0.5), "opt", low=0.0) == 0.5
    assert check_number(3, "opt") == 3.0


@pytest.mark.parametrize("value", ["yes", "no", 0, 1, None, 1.0, [True]])
def test_check_flag_refuses_all_but_bools(value: object) -> None:
    with pytest.raises(ArgumentError, match=r"^flag: expected True or False, received"):
        check_flag(value, "flag")


def test_check_flag_choice_and_seed_accept() -> None:
    assert check_flag(np.bool_(True), "flag") is True
    assert check_choice("b", "c", ("a", "b")) == "b"
    assert check_seed(2**64 - 1) == 2**64 - 1


@pytest.mark.parametrize("value", ["x", None, 1, ["a"]])
def test_check_choice_lists_the_choices(value: object) -> None:
    with pytest.raises(ArgumentError, match=r"^c: expected 'a', 'b' or 'z', received"):
        check_choice(value, "c", ("a", "b", "z"))


@pytest.mark.parametrize("value", [-1, 2**64, True, 1.5, "abc", None])
def test_check_seed_refuses(value: object) -> None:
    with pytest.raises(ArgumentError, match=r"^seed: expected an integer in 0..2\^64-1, received"):
        check_seed(value)


# ---------------------------------------------------------------------- svd_rank
@SETTINGS
@given(
    seed=st.integers(0, 2**31 - 1),
    m=st.integers(1, 7),
    n=st.integers(1, 7),
    data=st.data(),
)
def test_svd_rank_of_a_known_rank_product(seed: int, m: int, n: int, data: st.DataObject) -> None:
    k = data.draw(st.integers(0, min(m, n)))
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(m, k)) @ rng.normal(size=(k, n)) if k else np.zeros((m, n))
    rank, s, tol = svd_rank(a)
    assert rank == k
    assert rank == np.linalg.matrix_rank(a)
    assert s.shape == (min(m, n),)
    assert np.all(np.diff(s) <= 0)
    np.testing.assert_allclose(s, np.linalg.svd(a, compute_uv=False), rtol=1e-12, atol=1e-12)
    assert tol == pytest.approx(max(m, n) * np.finfo(float).eps * (s[0] if s.size else 0.0))


@SETTINGS
@given(a=matrices(), tol=st.floats(0, 1e3, allow_nan=False))
def test_svd_rank_agrees_with_numpy_at_any_tolerance(a: np.ndarray, tol: float) -> None:
    rank, s, used = svd_rank(a, tol)
    assert used == tol
    assert rank == int(np.sum(np.linalg.svd(a, compute_uv=False) > tol))
    assert rank == np.linalg.matrix_rank(a, tol=tol) or np.any(np.isclose(s, tol))


@pytest.mark.parametrize("tol", [-1.0, float("nan"), float("inf")])
def test_svd_rank_rejects_bad_tolerance(tol: float) -> None:
    with pytest.raises(ArgumentError, match="tol"):
        svd_rank(np.eye(2), tol)
