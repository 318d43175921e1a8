"""Observability of LPV models over a scheduling grid (the robots' ``A(phi_dot)``).

Frozen-parameter checks with :func:`coopdiag.analysis.observability.observability` at
every grid point; the worst point is the one with the smallest rank, then the smallest
decision margin.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation import as_matrix
from coopdiag.analysis.observability import ObservabilityReport, observability
from coopdiag.errors import ArgumentError, DimensionError
from coopdiag.models.registry import OutputSetName, select_outputs
from coopdiag.models.robot import RobotModel

__all__ = [
    "DEFAULT_PHIDOT_GRID",
    "LPVObservabilityReport",
    "lpv_observability",
    "robot_observability",
]

FloatArray = NDArray[np.float64]


def _ro(a: NDArray[Any]) -> NDArray[Any]:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class LPVObservabilityReport:
    """Result of :func:`lpv_observability`: observability over a scheduling grid.

    Attributes
    ----------
    values : tuple
        The grid points, in the order given.
    ranks : ndarray of int, shape (len(values),)
        Rank (observable dimension) at each point.
    relative_margin : ndarray, shape (len(values),)
        :attr:`ObservabilityReport.margin` at each point: the smallest factor between a
        staircase singular value and its tolerance (how far the closest rank decision is
        from flipping; ``inf`` when every decision is exact).
    n : int
        Number of states.
    min_rank : int
        The worst (smallest) rank over the grid.
    worst_index : int
        Index of the worst point: smallest rank, then smallest margin.
    worst_value : object
        ``values[worst_index]``.
    worst : ObservabilityReport
        Full report at the worst point.
    observable_everywhere : bool
        ``min_rank == n``.
    """

    values: tuple[Any, ...]
    ranks: NDArray[np.int64]
    relative_margin: FloatArray
    n: int
    min_rank: int
    worst_index: int
    worst_value: Any
    worst: ObservabilityReport
    observable_everywhere: bool

    def __str__(self) -> str:
        return (
            f"rank O over {len(self.values)} scheduling values: min {self.min_rank} of "
            f"{self.n} at {self.worst_value!r}; observable everywhere: "
            f"{self.observable_everywhere}"
        )


def lpv_observability(
    A_of: Callable[[Any], ArrayLike],
    C: ArrayLike,
    grid: Iterable[Any],
    tol: float | None = None,
) -> LPVObservabilityReport:
    """Check observability of ``(A(theta), C)`` at every scheduling value of a grid.

    A grid check is necessary, not sufficient, for the LPV model (frozen-parameter
    observability at every point; nothing is claimed between points).

    Parameters
    ----------
    A_of : callable
        ``A_of(theta) -> (n, n)`` state matrix at scheduling value theta (e.g.
        ``Omni3().A`` with theta = phi_dot).
    C : array_like, shape (p, n)
        Output matrix (constant).
    grid : iterable
        Scheduling values (scalars or tuples, passed to ``A_of`` as given); not empty.
    tol : float, optional
        Staircase tolerance, as in :func:`~coopdiag.analysis.observability.observability`.

    Returns
    -------
    LPVObservabilityReport

    Raises
    ------
    DimensionError
        ``A_of`` not callable, an empty grid, A of inconsistent size over the grid, or
        bad shapes / non-finite entries.
    """
    if not callable(A_of):
        raise ArgumentError(
            f"A_of: expected a callable theta -> A(theta), received {type(A_of).__name__}"
        )
    if isinstance(grid, np.ndarray):
        values: tuple[Any, ...] = tuple(grid.tolist()) if grid.ndim == 1 else tuple(
            tuple(row) for row in grid.tolist()
        )
    else:
        values = tuple(grid)
    if not values:
        raise DimensionError("grid: expected at least one scheduling value, received none")
    Cm = as_matrix(C, "C")
    ranks: list[int] = []
    margins: list[float] = []
    reports: list[ObservabilityReport] = []
    for k, v in enumerate(values):
        Am = as_matrix(A_of(v), f"A_of({v!r})", square=True, rows=Cm.shape[1])
        if k and Am.shape[0] != reports[0].n:
            raise DimensionError(
                f"A_of({v!r}): expected shape {(reports[0].n,) * 2}, received {Am.shape}"
            )
        rep = observability(Am, Cm, tol=tol)
        reports.append(rep)
        ranks.append(rep.rank)
        margins.append(rep.margin)
    r_arr = np.asarray(ranks, dtype=np.int64)
    m_arr = np.asarray(margins, dtype=np.float64)
    worst = int(np.lexsort((m_arr, r_arr))[0])
    n = reports[0].n
    return LPVObservabilityReport(
        values=values,
        ranks=_ro(r_arr),
        relative_margin=_ro(m_arr),
        n=n,
        min_rank=int(r_arr.min()),
        worst_index=worst,
        worst_value=values[worst],
        worst=reports[worst],
        observable_everywhere=bool(r_arr.min() == n),
    )


#: Default phi_dot grid (rad/s) of :func:`robot_observability`.
DEFAULT_PHIDOT_GRID: tuple[float, ...] = tuple(float(w) for w in np.linspace(-2.0, 2.0, 9))


def robot_observability(
    model: RobotModel,
    C: OutputSetName | ArrayLike = "paper",
    phidot_grid: Sequence[float] | FloatArray | None = None,
    tol: float | None = None,
) -> LPVObservabilityReport:
    """Observability of a robot's ``(A(phi_dot), C)`` over a grid of angular rates.

    Parameters
    ----------
    model : Omni3 or Unicycle (any :class:`~coopdiag.models.statespace.RobotModel`)
        The robot.
    C : {"paper", "augmented", "full"} or array_like
        An output set of :data:`coopdiag.models.registry.OUTPUT_SETS` (one meaning
        everywhere): ``"paper"``: ``model.C_paper`` (default); ``"augmented"``: the
        positions + ``C_paper``'s states; ``"full"``: ``model.C_full``; or a
        ``(p, n_states)`` output matrix.
    phidot_grid : sequence of float, optional
        Angular rates (rad/s); default nine points from -2 to 2 (``DEFAULT_PHIDOT_GRID``).
    tol : float, optional
        Staircase tolerance, as in :func:`~coopdiag.analysis.observability.observability`.

    Returns
    -------
    LPVObservabilityReport

    Raises
    ------
    ArgumentError
        An unknown output-set name.
    DimensionError
        Bad shapes, non-finite grid values.
    """
    Cm = select_outputs(model, C, "C")
    grid = DEFAULT_PHIDOT_GRID if phidot_grid is None else phidot_grid
    g = np.asarray(grid, dtype=np.float64)
    if g.ndim != 1 or g.size == 0 or not np.all(np.isfinite(g)):
        raise DimensionError(
            f"phidot_grid: expected a non-empty 1-D sequence of finite rates, received "
            f"shape {g.shape}"
        )
    return lpv_observability(model.A, Cm, g, tol=tol)
