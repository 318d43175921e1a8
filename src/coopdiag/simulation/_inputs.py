"""Engine stage: the inputs of a run in blocks of steps (references, faults, noise).

References, faults, disturbances and sensor noise are generated in blocks of about
``EngineOptions.block_values`` values per array (a small team: the whole run), drawing in
the documented order (for each block its disturbance noise, then its sensor noise). A block
ends on an event and the next starts there, so the low-pass disturbance noise carried
across a boundary continues exactly (nothing drawn twice): any block size gives the same
run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coopdiag.simulation import _pages
from coopdiag.simulation._setup import Setup
from coopdiag.simulation._state import Block
from coopdiag.simulation.profiles import disturbance_signal, fault_signal
from coopdiag.simulation.scenario import DisturbanceConfig, Scenario
from coopdiag.simulation.trajectories import TeamReferences

__all__ = ["FixedInputs", "disturbance_block", "fixed_inputs", "make_block", "team_references"]

FloatArray = NDArray[np.float64]


def disturbance_block(
    cfg: DisturbanceConfig, R: int, q: int, t: FloatArray, rng: np.random.Generator,
    carry: dict[str, Any],
) -> FloatArray:
    """:func:`disturbance_signal` on a block of the half-step grid, continued across blocks.

    The first block is :func:`disturbance_signal` itself (the same draws and operations).
    A later block starts at the previous block's last half step (shared), so its first
    noise sample is the carried one and the low-pass recursion continues from it:
    ``n_{j+1} = a n_j + sqrt(1 - a^2) w_j``.
    """
    if cfg.noise_std <= 0 or t.size == 0:
        return disturbance_signal(cfg, R, q, t, rng)
    from scipy.signal import lfilter

    base = disturbance_signal(cfg.model_copy(update={"amplitude": 1.0, "noise_std": 0.0}),
                              R, q, t, rng)
    h = float(t[1] - t[0]) if t.size > 1 else 1.0
    a = math.exp(-2.0 * math.pi * cfg.noise_bandwidth * h)
    if "n" not in carry:  # as disturbance_signal: stationary from the first sample
        w = rng.standard_normal((t.size, R, q))
        drive = w * math.sqrt(1.0 - a * a)
        drive[0] = w[0]
        n = lfilter([1.0], [1.0, -a], drive, axis=0)
    else:
        n = np.empty((t.size, R, q))
        n[0] = carry["n"]
        if t.size > 1:
            w = rng.standard_normal((t.size - 1, R, q))
            n[1:] = lfilter([1.0], [1.0, -a], w * math.sqrt(1.0 - a * a), axis=0,
                            zi=(a * carry["n"])[None])[0]
    carry["n"] = n[-1].copy()
    out = base
    out += cfg.noise_std * n
    return np.asarray(cfg.amplitude * out, dtype=np.float64)


def team_references(scn: Scenario) -> TeamReferences:
    """The team's reference paths gathered for :func:`make_block` (once per run)."""
    return TeamReferences.of([rc.reference for rc in scn.robots], scn.heading_law())


@dataclass(frozen=True)
class FixedInputs:
    """The inputs of steps ``[kb, ke)`` that draw nothing (:func:`fixed_inputs`)."""

    kb: int
    ke: int
    ref_x: FloatArray
    ref_a: FloatArray
    fault_half: FloatArray
    dist_half: FloatArray | None  # the disturbance when it has no noise, else None


#: Passed where a generator is required but nothing is drawn (a noise-free disturbance).
_NO_DRAWS = np.random.Generator(np.random.PCG64(0))


def fixed_inputs(scn: Scenario, S: Setup, kb: int, ke: int,
                 refs: TeamReferences) -> FixedInputs:
    """References, faults and (without noise) the disturbance of steps ``[kb, ke)``.

    Nothing here draws from the run's generator, so it may be computed ahead of its
    block, on another thread (the engine does, while the current block runs): the same
    arrays whenever they are computed.
    """
    dt, N = S.dt, S.N
    t_step = np.arange(kb, ke) * dt
    ref_x, ref_a = refs.at(t_step)
    h_end = min(2 * ke, 2 * N)
    t_half = np.arange(2 * kb, h_end + 1, dtype=np.float64) * (0.5 * dt)
    fault_half = fault_signal(scn.faults, S.R, S.r, t_half)
    dist = None
    if scn.disturbance.noise_std <= 0 or t_half.size == 0:  # disturbance_block: no draws
        dist = disturbance_signal(scn.disturbance, S.R, S.q, t_half, _NO_DRAWS)
    return FixedInputs(kb, ke, ref_x, ref_a, fault_half, dist)


def _reused(carry: dict[str, Any], key: str, shape: tuple[int, int, int]) -> FloatArray:
    """A C-contiguous (shape) view of the run's buffer ``carry[key]``, grown when too small.

    The previous block's array of that name is overwritten: a block's arrays are dead once
    the engine asks for the next block.
    """
    buf = carry.get(key)
    if buf is None or buf.shape[0] < shape[0] or buf.shape[1:] != shape[1:]:
        buf = _pages.empty(*shape)
        carry[key] = buf
    out: FloatArray = buf[: shape[0]]
    return out


def make_block(
    scn: Scenario, S: Setup, kb: int, ke: int, rng: np.random.Generator,
    carry: dict[str, Any],
) -> Block:
    """Generate the inputs of steps ``[kb, ke)``, drawing in the documented order.

    ``carry`` is the run's (empty at its first block): what a block leaves to the next,
    the disturbance noise's last sample (``"n"``), the team's reference paths gathered
    once (``"refs"``, :func:`team_references`) and, when the engine started it, a future
    of this block's :func:`fixed_inputs` (``"ahead"``; used if its steps are this
    block's, else computed here).
    """
    if "refs" not in carry:
        carry["refs"] = team_references(scn)
    ahead = carry.pop("ahead", None)  # a Future of fixed_inputs, started by the engine
    fixed = None if ahead is None else ahead.result()
    if fixed is None or (fixed.kb, fixed.ke) != (kb, ke):
        fixed = fixed_inputs(scn, S, kb, ke, carry["refs"])
    ref_x, ref_a, fault_half = fixed.ref_x, fixed.ref_a, fixed.fault_half
    dist_half = fixed.dist_half
    if dist_half is None:  # its noise continues from the previous block's (drawn here)
        t_half = np.arange(2 * kb, min(2 * ke, 2 * S.N) + 1, dtype=np.float64) * (0.5 * S.dt)
        dist_half = disturbance_block(scn.disturbance, S.R, S.q, t_half, rng, carry)
    j0 = -(-kb // S.timing.sensor_every)
    rows = max(0, (ke - 1) // S.timing.sensor_every - j0 + 1)
    if np.any(S.noise_std > 0):
        # drawn into the previous block's array (the engine holds one block at a time):
        # the same numbers as a fresh array, without its first touch (docs/architecture.md)
        noise = _reused(carry, "noise", (rows, S.R, S.p))
        rng.standard_normal(out=noise)
        noise *= S.noise_std  # in place: the same numbers, one block-sized array less
    else:
        noise = np.zeros((rows, S.R, S.p))
    return Block(kb=kb, ke=ke, j0=j0,
                  ref_x=np.ascontiguousarray(ref_x), ref_a=np.ascontiguousarray(ref_a),
                  fault_half=np.ascontiguousarray(fault_half),
                  dist_half=np.ascontiguousarray(dist_half),
                  noise=np.ascontiguousarray(noise))
