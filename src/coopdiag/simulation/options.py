"""The team engine's limits and switches, as one documented options object.

:class:`EngineOptions` is passed to :func:`coopdiag.simulation.engine.simulate`
(``options=``); every field has a default that is the engine's behaviour without it. None
of them changes the mathematics of a run: they bound memory (input blocks, stored
ranges), set the team size above which the matrix-free iterative localization solver is
used and that solver's tolerances (the solver itself is the one of the solver table,
:mod:`coopdiag.cooperation.solvers`), and choose the serial or the parallel compiled
kernel (the same numbers, bit for bit). Every value is checked at construction: a bad one
raises :class:`~coopdiag.errors.ArgumentError` naming the field
(``EngineOptions.<field>``), the accepted values and the value received.
"""

from __future__ import annotations

from dataclasses import dataclass

from coopdiag._validation.options import check_flag, check_int, check_number
from coopdiag.cooperation._loc_options import check_cg_rtol, check_tol

__all__ = ["EngineOptions"]


@dataclass(frozen=True)
class EngineOptions:
    """Limits of the team engine (memory bounds, large-team solver threshold, threads).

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
        ``1 + ||x||_inf`` (> 0, default 1e-6). Measured on a 1000-robot team
        (docs/paper-notes.md, L8): the fixes differ from the exact centralized solution by
        < 1e-6 m (the CRLB is ~0.02 m).
    iterative_cg_rtol : float
        Its conjugate-gradient relative tolerance, in (0, 1) (default 1e-4).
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

    Raises
    ------
    ArgumentError
        A value of the wrong type (``True`` or ``2.0`` for an integer, ``"yes"`` for a
        bool, a string for a number) or out of its range; the message names the field.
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
        f = "EngineOptions."
        check_number(self.pair_margin, f + "pair_margin", low=0.0)
        check_int(self.ranges_store_max, f + "ranges_store_max", low=1, high=None)
        check_int(self.block_values, f + "block_values", low=1, high=None)
        check_int(self.chunk_values, f + "chunk_values", low=1, high=None)
        check_int(self.iterative_above, f + "iterative_above", low=0, high=None)
        check_int(self.parallel_above, f + "parallel_above", low=0, high=None)
        # the solver's own checks of tol= and cg_rtol=, so a run never fails at its
        # first fix on a value accepted here
        check_tol(self.iterative_tol, f + "iterative_tol")
        check_cg_rtol(self.iterative_cg_rtol, f + "iterative_cg_rtol")
        check_flag(self.parallel, f + "parallel")

    def use_parallel(self, robots: int) -> bool:
        """Whether a team of ``robots`` runs the parallel kernel."""
        return self.parallel and robots >= self.parallel_above
