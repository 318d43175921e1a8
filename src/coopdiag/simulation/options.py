"""The team engine's limits and switches, as one documented options object.

:class:`EngineOptions` is passed to :func:`coopdiag.simulation.engine.simulate`
(``options=``); every field has a default that is the engine's behaviour without it. None
of them changes the mathematics of a run: they bound memory (input blocks, stored
ranges), choose the localization solver of large teams and its tolerances, and choose the
serial or the parallel compiled kernel (the same numbers, bit for bit).
"""

from __future__ import annotations

from dataclasses import dataclass

from coopdiag.errors import DimensionError

__all__ = ["EngineOptions"]


@dataclass(frozen=True)
class EngineOptions:
    """Limits of the team engine (memory bounds, large-team solver, threads).

    Attributes
    ----------
    pair_margin : float
        Extra distance (m, default 1.0) around each robot's reference path (its bounding
        disk) within which it is assumed to stay when the candidate range pairs are
        chosen at set-up; a robot found farther out has its disk widened.
    ranges_store_max : int
        Most range values kept in ``SimulationResult.ranges`` (fixes x pairs, default
        2 000 000); beyond, only the pairs of robot 0 are stored (the memory bound of
        large teams).
    block_values : int
        The inputs (references, faults, disturbances, sensor noise) are generated in blocks
        of about this many values per (steps, robots, 6) array (default 2**20), not for
        the whole run at once. Any value gives the same run.
    iterative_above : int
        Teams of more robots than this (default 8) localize with the matrix-free iterative
        solver; it is faster from ~5 robots on (0.31 against 0.41 ms per fix at 10 robots,
        0.36 against 1.25 at 30) and has no (2k x 2k) eigendecomposition.
    iterative_tol : float
        Gauss–Newton step tolerance of the iterative solver, relative to
        ``1 + ||x||_inf`` (default 1e-6). Measured on a 1000-robot team
        (docs/paper-notes.md, L8): the fixes differ from the exact centralized solution by
        < 1e-6 m (the CRLB is ~0.02 m).
    iterative_cg_rtol : float
        Its conjugate-gradient relative tolerance (default 1e-4).
    parallel : bool
        Run the compiled kernel's per-robot work (plant, observers, residual, control) on
        all cores (numba ``prange`` over robots; default True). The robots of an interval
        between two localization events are independent, so the parallel and the serial
        kernel compute the same numbers bit for bit. ``False`` keeps the single-thread
        kernel (e.g. inside a process pool of campaign workers).
    parallel_above : int
        The parallel kernel is used for teams of at least this many robots (default 16);
        a smaller team runs the serial kernel (thread start-up would cost more than it
        saves: an interval between two fixes is ~10 steps).
    chunk_values : int
        A streamed run (``simulate(..., stream=...)``, :mod:`coopdiag.simulation.stream`)
        keeps about this many values per stored (T, R, n) series in memory (default
        2**20: 17 samples of a 10 000-robot team's 6 states, 8 MB) and writes them to
        disk when full; the result's assembly and metrics read the files in chunks of
        robots of about as many values. Any value gives the same run.
    """

    pair_margin: float = 1.0
    ranges_store_max: int = 2_000_000
    block_values: int = 1 << 20
    iterative_above: int = 8
    iterative_tol: float = 1e-6
    iterative_cg_rtol: float = 1e-4
    parallel: bool = True
    parallel_above: int = 16
    chunk_values: int = 1 << 20

    def __post_init__(self) -> None:
        positive = {"ranges_store_max": self.ranges_store_max,
                    "block_values": self.block_values,
                    "chunk_values": self.chunk_values}
        for name, value in positive.items():
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise DimensionError(
                    f"EngineOptions.{name}: expected a positive integer, received {value!r}")
        for name, value in (("iterative_above", self.iterative_above),
                            ("parallel_above", self.parallel_above)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise DimensionError(
                    f"EngineOptions.{name}: expected a non-negative integer, "
                    f"received {value!r}")
        for name, fvalue in (("pair_margin", self.pair_margin),
                             ("iterative_tol", self.iterative_tol),
                             ("iterative_cg_rtol", self.iterative_cg_rtol)):
            ok = isinstance(fvalue, (int, float)) and not isinstance(fvalue, bool)
            if not ok or not (fvalue >= 0 if name == "pair_margin" else fvalue > 0) or \
                    fvalue != fvalue or fvalue == float("inf"):
                raise DimensionError(
                    f"EngineOptions.{name}: expected a finite "
                    f"{'non-negative' if name == 'pair_margin' else 'positive'} number, "
                    f"received {fvalue!r}")
        if not isinstance(self.parallel, bool):
            raise DimensionError(
                f"EngineOptions.parallel: expected True or False, received {self.parallel!r}")

    def use_parallel(self, robots: int) -> bool:
        """Whether a team of ``robots`` runs the parallel kernel."""
        return self.parallel and robots >= self.parallel_above
