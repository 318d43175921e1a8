"""Input blocks: the inputs that draw nothing, computed ahead on another thread."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from coopdiag import Scenario
from coopdiag.simulation import _inputs
from coopdiag.simulation._setup import prepare


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return Scenario.paper().with_overrides({"simulation.duration": 0.5})


@pytest.mark.parametrize("noise_std", [0.0, 0.4])
@pytest.mark.parametrize("ahead_span", ["same", "other"])
def test_a_block_from_inputs_computed_ahead_is_the_same_block(paper, noise_std, ahead_span):
    # the engine computes the next block's references, faults and noise-free disturbance
    # on a thread while the current block runs; the block (and the generator's state
    # after it) must be the same as made in one go; a future for other steps is ignored
    scn = paper.with_overrides({"disturbance.noise_std": noise_std})
    S = prepare(scn)
    kb, ke = 10, 31

    def make(ahead: bool) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
        rng, carry = np.random.default_rng(3), {}
        _inputs.make_block(scn, S, 0, kb, rng, carry)  # a first block: carries its noise
        if ahead:
            span = (kb, ke) if ahead_span == "same" else (kb, ke + 5)
            with ThreadPoolExecutor(1) as pool:
                carry["ahead"] = pool.submit(_inputs.fixed_inputs, scn, S, *span,
                                             carry["refs"])
                blk = _inputs.make_block(scn, S, kb, ke, rng, carry)
            assert "ahead" not in carry
        else:
            blk = _inputs.make_block(scn, S, kb, ke, rng, carry)
        return tuple(blk)[3:], rng.random(3)

    (arrays, after), (arrays_ahead, after_ahead) = make(False), make(True)
    for a, b in zip(arrays, arrays_ahead, strict=True):
        assert a.shape == b.shape and np.array_equal(a, b)
    assert np.array_equal(after, after_ahead)  # the same draws, in the same order


def test_fixed_inputs_leave_the_noisy_disturbance_to_the_block(paper):
    S = prepare(paper.with_overrides({"disturbance.noise_std": 0.4}))
    refs = _inputs.team_references(paper)
    noisy = _inputs.fixed_inputs(paper.with_overrides({"disturbance.noise_std": 0.4}), S, 0,
                                 20, refs)
    quiet = _inputs.fixed_inputs(paper, S, 0, 20, refs)
    assert noisy.dist_half is None and quiet.dist_half is not None
    assert quiet.ref_x.shape == (20, S.R, 6) and quiet.fault_half.shape[0] == 41
