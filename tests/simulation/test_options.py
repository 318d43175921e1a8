"""EngineOptions: every bad value is an ArgumentError naming ``EngineOptions.<field>``."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from coopdiag.errors import ArgumentError
from coopdiag.simulation.options import EngineOptions

BAD = [
    # the reviewer's (DimensionError before; iterative_cg_rtol=5.0 accepted)
    ("ranges_store_max", 0), ("block_values", "x"), ("parallel", "yes"),
    ("iterative_cg_rtol", 5.0),
    # more
    ("ranges_store_max", True), ("ranges_store_max", 1.5), ("block_values", None),
    ("iterative_above", -1), ("iterative_above", True), ("iterative_above", 8.0),
    ("parallel_above", "16"), ("pair_margin", -0.1), ("pair_margin", float("inf")),
    ("pair_margin", "1"), ("pair_margin", True), ("iterative_tol", 0.0),
    ("iterative_tol", float("nan")), ("iterative_tol", "1e-6"), ("iterative_cg_rtol", 0.0),
    ("iterative_cg_rtol", 1.0), ("iterative_cg_rtol", None), ("parallel", 1),
    ("parallel", None),
]


@pytest.mark.parametrize(("field", "value"), BAD, ids=[f"{f}={v!r}" for f, v in BAD])
def test_a_bad_value_is_an_argument_error_naming_the_field(field: str, value: Any) -> None:
    with pytest.raises(ArgumentError, match=rf"^EngineOptions\.{field}: expected .* received"):
        EngineOptions(**{field: value})


def test_the_solver_tolerances_are_checked_as_the_solver_checks_them() -> None:
    # the range of iterative_cg_rtol is the solver's cg_rtol range, (0, 1), named here
    with pytest.raises(ArgumentError, match=r"EngineOptions\.iterative_cg_rtol: expected a "
                                            r"finite number > 0 and < 1, received 5\.0"):
        EngineOptions(iterative_above=0, iterative_cg_rtol=5.0)


def test_good_values_are_kept() -> None:
    o = EngineOptions(pair_margin=0, ranges_store_max=np.int64(5), iterative_above=0,
                      iterative_cg_rtol=0.5, parallel=np.bool_(False))
    assert o.pair_margin == 0 and o.ranges_store_max == 5 and not o.use_parallel(100)
