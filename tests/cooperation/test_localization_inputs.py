"""``localize`` refuses complex ranges and starts, like complex anchors (no silent cast)."""

from __future__ import annotations

import numpy as np
import pytest

from coopdiag.cooperation.localization import localize
from coopdiag.errors import ArgumentError, DimensionError

ANCHORS = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
PAIRS = np.array([[0, 3], [1, 3], [2, 3]])
TRUE = np.array([3.0, 4.0])
D = np.linalg.norm(ANCHORS - TRUE, axis=1)


@pytest.mark.parametrize("kw", [
    {"distances": D + 0.5j},
    {"distances": D, "x0": np.ones((1, 2)) + 1j},
    {"distances": [str(v) for v in D]},
], ids=["complex-distances", "complex-x0", "string-distances"])
def test_complex_or_string_inputs_are_refused(kw: dict[str, object]) -> None:
    name = "x0" if "x0" in kw else "distances"
    # the wrong type, not the wrong shape: ArgumentError (docs/architecture.md, "Errors")
    with pytest.raises(ArgumentError, match=rf"^{name}: expected (real numbers|a numeric)"):
        localize(ANCHORS, PAIRS, **kw)  # type: ignore[arg-type]


def test_real_inputs_still_solve() -> None:
    r = localize(ANCHORS, PAIRS, D, x0=np.ones((1, 2)))
    np.testing.assert_allclose(r.positions, [TRUE], atol=1e-8)


_A = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 9.0]])
_PAIRS = np.array([[0, 3], [1, 3], [2, 3], [0, 4], [1, 4], [2, 4], [3, 4]])
_NODES = np.vstack([_A, [[5.0, 3.0], [3.0, 6.0]]])
_D = np.linalg.norm(_NODES[_PAIRS[:, 0]] - _NODES[_PAIRS[:, 1]], axis=1)


@pytest.mark.parametrize("sigma", [0.1 + 0j, "0.1", True, np.bool_(True)])
def test_sigma_that_is_not_a_real_number_is_refused(sigma: object) -> None:
    with pytest.raises(ArgumentError, match="sigma"):
        localize(_A, _PAIRS, _D, sigma=sigma)  # type: ignore[arg-type]


def test_an_empty_batch_is_refused_by_name() -> None:
    with pytest.raises(DimensionError, match="empty batch"):
        localize(_A, _PAIRS, np.zeros((0, _PAIRS.shape[0])))
    assert localize(_A, _PAIRS, _D, sigma=0.1).trusted.all()  # the same layout, solved


@pytest.mark.parametrize("rows", [1, 3])
def test_x0_with_another_robot_count_names_x0(rows: int) -> None:
    # the pairs name 2 robots: an x0 of 1 or 3 rows is x0's error, not "robot 2 appears
    # in no range pair" (review of issue 10, finding 5)
    with pytest.raises(DimensionError, match=rf"^x0 has shape \({rows}, 2\): {rows} robot "
                       r"rows, but the pairs name 2 robots; pass x0 of shape \(\.\.\., 2, 2\)"):
        localize(_A, _PAIRS, _D, x0=np.ones((rows, 2)))


def test_x0_with_the_pairs_robot_count_solves() -> None:
    r = localize(_A, _PAIRS, _D, x0=_NODES[3:] + 0.3)
    np.testing.assert_allclose(r.positions, _NODES[3:], atol=1e-8)


@pytest.mark.parametrize("kw", [
    {"distances": _D * 1e154}, {"distances": _D * 1e300},
    {"distances": _D, "x0": np.full((2, 2), 1e200)},
], ids=["ranges-1e154", "ranges-1e300", "x0-1e200"])
def test_values_whose_squares_overflow_are_refused_by_name(kw: dict[str, object]) -> None:
    # a numpy LinAlgError before (review of issue 10, finding 4)
    name = "x0" if "x0" in kw else "distances"
    with pytest.raises(DimensionError, match=rf"^{name}: expected .*overflow"):
        localize(_A, _PAIRS, **kw)  # type: ignore[arg-type]
