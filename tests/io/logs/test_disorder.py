"""Late / duplicate / gap rules against hand-worked cases."""

from __future__ import annotations

import numpy as np
import pytest

from coopdiag.io.logs.disorder import gaps, late_mask, sort_dedup


def test_late_mask_hand_case() -> None:
    t = np.array([0.0, 1.0, 0.7, 0.4, 2.0, 1.45, 1.55])
    arrival = np.arange(7.0)
    # newest before each: -, 0, 1, 1, 1, 2, 2 -> late if t < newest - 0.5
    assert late_mask(t, arrival, 0.5).tolist() == [False, False, False, True, False, True,
                                                   False]
    # arrival order decides, not the order of the arrays
    assert late_mask(t[::-1], arrival[::-1], 0.5).tolist() == [False, True, False, True,
                                                               False, False, False]
    assert not late_mask(t, arrival, 10.0).any()


def test_clock_jump_back_drops_until_caught_up() -> None:
    t = np.r_[np.arange(10.0), np.arange(10.0) + 5.0]  # clock reset by 5 s at arrival 10
    late = late_mask(t, np.arange(20.0), 0.5)
    assert late.sum() == 4 and late[10:14].all()  # stamps 5..8 are behind 9 - 0.5


def test_sort_dedup_keeps_the_first_of_equal_keys() -> None:
    t = np.array([2.0, 1.0, 2.0, 1.0, 1.0])
    a = np.array([0, 0, 0, 1, 0])
    keep, dup = sort_dedup(t, a)
    assert keep.tolist() == [1, 3, 0] and dup == 2
    keep, dup = sort_dedup(t)
    assert keep.tolist() == [1, 0] and dup == 3


@pytest.mark.parametrize(("t", "want"), [
    (np.arange(0, 10, 0.1), (0, 0.0, 0.0)),
    (np.r_[np.arange(0, 5, 0.1), np.arange(65, 70, 0.1)], (1, 60.1, 4.9)),
])
def test_gaps(t: np.ndarray, want: tuple[int, float, float]) -> None:
    n, longest, at = gaps(t)
    assert n == want[0]
    assert longest == pytest.approx(want[1]) and at == pytest.approx(want[2])
