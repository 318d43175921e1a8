"""Large teams: the paper's circles tiled over a field with a beacon grid.

:func:`team_scenario` lays out ``n`` robots the way the paper lays out three (§6): groups of
``robots_per_circle`` robots share a circle of radius ``radius`` (4 m, the paper's), evenly
spaced on it, one lap per ``period``. The circles are centred on a square grid of cells of
side ``cell`` (row-major, as square as possible); beacons sit on a square grid of spacing
``beacon_spacing`` covering the field (its corners included). Everything that is not the
geometry (robot model, sensors, ranging noise, observer, control, diagnosis, disturbance)
is the paper scenario's (``coopdiag/data/paper.toml``), so a team run differs from the
paper's only in size.

Localizability by construction (checked, not assumed): with the defaults (cells and beacon
spacing 10 m, circles of radius 4 m centred in the cells, communication range 12 m), a
robot anywhere on its circle is within range of at least two beacons (the second-nearest
corner of its cell is at most ``|(5 - 2 sqrt 2, 5 + 2 sqrt 2)| = 8.1`` m away) and of the
other robots of its circle (``4 sqrt(3) = 6.9`` m apart for three robots), so a robot of a
full circle always has at least four range partners with a path to a beacon (a robot
alone on the last circle has the beacons and the robots of the neighbouring cells).
:func:`team_scenario` verifies at t = 0 that every robot has at least three partners and a
path to a beacon, and raises otherwise (e.g. for a too short ``comm_range``).

The circle of each group starts at phase ``g * golden_angle`` (``g`` the group index) so
that neighbouring groups do not move in lockstep.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from coopdiag.errors import NotLocalizableError, ScenarioError
from coopdiag.simulation.scenario import Scenario
from coopdiag.simulation.scenario_faults import FaultConfig

__all__ = ["team_layout", "team_scenario"]

_GOLDEN = math.pi * (3.0 - math.sqrt(5.0))


def _check_positive(name: str, value: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ScenarioError(f"{name}: expected a positive finite number, received {value!r}")
    return v


def team_layout(
    n_robots: int,
    *,
    robots_per_circle: int = 3,
    cell: float = 10.0,
    beacon_spacing: float = 10.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Circle centres, phases and beacon positions of a tiled team (see the module notes).

    Parameters
    ----------
    n_robots : int
        Team size, >= 1.
    robots_per_circle : int
        Robots sharing one circle, >= 1 (the paper: 3). The last circle may hold fewer.
    cell : float
        Side (m) of the square cell of one circle.
    beacon_spacing : float
        Spacing (m) of the square beacon grid.

    Returns
    -------
    centers : ndarray, shape (n_robots, 2)
        Centre of each robot's circle (m).
    phases : ndarray, shape (n_robots,)
        Angular position of each robot on its circle at t = 0 (rad).
    beacons : ndarray, shape (a, 2)
        Beacon positions (m), row-major over the grid.

    Raises
    ------
    ScenarioError
        Non-positive sizes.
    """
    if isinstance(n_robots, bool) or not isinstance(n_robots, (int, np.integer)) or n_robots < 1:
        raise ScenarioError(f"n_robots: expected an integer >= 1, received {n_robots!r}")
    if (
        isinstance(robots_per_circle, bool)
        or not isinstance(robots_per_circle, (int, np.integer))
        or robots_per_circle < 1
    ):
        raise ScenarioError(
            f"robots_per_circle: expected an integer >= 1, received {robots_per_circle!r}"
        )
    cell = _check_positive("cell", cell)
    spacing = _check_positive("beacon_spacing", beacon_spacing)
    n = int(n_robots)
    q = int(robots_per_circle)
    n_groups = -(-n // q)
    cols = math.ceil(math.sqrt(n_groups))
    rows = -(-n_groups // cols)
    g = np.arange(n) // q  # group of each robot
    slot = np.arange(n) % q
    centers = np.column_stack([(g % cols + 0.5) * cell, (g // cols + 0.5) * cell])
    phases = np.mod(g * _GOLDEN + 2.0 * math.pi * slot / q, 2.0 * math.pi)
    nx = math.ceil(cols * cell / spacing - 1e-9) + 1
    ny = math.ceil(rows * cell / spacing - 1e-9) + 1
    bx, by = np.meshgrid(np.arange(nx) * spacing, np.arange(ny) * spacing)
    beacons = np.column_stack([bx.ravel(), by.ravel()])
    return centers, phases, beacons


def team_scenario(
    n_robots: int,
    *,
    seed: int = 0,
    duration: float = 100.0,
    dt: float = 0.01,
    ranging_rate: float = 10.0,
    comm_range: float = 12.0,
    beacon_spacing: float = 10.0,
    cell: float = 10.0,
    radius: float = 4.0,
    period: float = 50.0,
    robots_per_circle: int = 3,
    store_every: int = 10,
    faults: Sequence[FaultConfig | Mapping[str, Any]] = (),
    overrides: Mapping[str, Any] | None = None,
) -> Scenario:
    """A team of ``n_robots`` robots on the paper's circles, tiled over a beacon grid.

    See the module notes for the layout and why every robot is localizable. Robot ``i``
    follows ``p_d = c_i + radius [cos, sin](omega t + phase_i)`` with the heading
    ``phi_d = omega t`` (the paper's reference, §6), ``omega = 2 pi / period``.

    Parameters
    ----------
    n_robots : int
        Team size, >= 1.
    seed : int
        ``simulation.seed``.
    duration, dt : float
        Simulated time and integration step (s).
    ranging_rate : float
        Ranging / localization rate (Hz); ``1 / (ranging_rate dt)`` a whole number.
    comm_range : float
        Communication and ranging range (m): only nodes this close range to each other.
    beacon_spacing : float
        Spacing (m) of the square beacon grid.
    cell : float
        Side (m) of the square cell of each circle (> ``2 radius``).
    radius : float
        Radius (m) of the circles (the paper's 4 m).
    period : float
        Time (s) of one lap (the paper scenario's 50 s).
    robots_per_circle : int
        Robots per circle (the paper's 3).
    store_every : int
        Store one sample in ``store_every`` steps (default 10: at dt = 0.01 s, 10 Hz, which
        keeps a 1000-robot, 100 s run's stored series at ~50 MB per state array).
    faults : sequence of FaultConfig or mapping
        Faults to inject (``[[faults]]`` tables; default none: a nominal team).
    overrides : mapping, optional
        Further dotted-path overrides applied last (:meth:`Scenario.with_overrides` syntax
        for the tables, e.g. ``{"ranging.sigma": 0.1}``).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Bad sizes (non-positive, ``cell <= 2 radius``), or an invalid resulting scenario.
    NotLocalizableError
        Some robot has fewer than 3 range partners (beacons or robots) within
        ``comm_range`` at t = 0, or no path to a beacon: the message names them and
        suggests a longer ``comm_range`` or a denser beacon grid.
    """
    radius = _check_positive("radius", radius)
    cell = _check_positive("cell", cell)
    comm = _check_positive("comm_range", comm_range)
    if cell <= 2.0 * radius:
        raise ScenarioError(
            f"cell: expected a cell side > 2 radius = {2.0 * radius:g} m (circles must not "
            f"overlap), received {cell:g}"
        )
    centers, phases, beacons = team_layout(
        n_robots, robots_per_circle=robots_per_circle, cell=cell, beacon_spacing=beacon_spacing
    )
    start = centers + radius * np.column_stack([np.cos(phases), np.sin(phases)])
    _check_partners(start, beacons, comm)
    data = Scenario.paper().model_dump(mode="python")
    data["simulation"].update(
        {"seed": int(seed), "duration": float(duration), "dt": float(dt),
         "store_every": int(store_every)}
    )
    data["robots"] = [
        {
            "model": "omni3",
            "coefficients": "physical",
            "reference": {
                "kind": "circle",
                "center": (float(c[0]), float(c[1])),
                "radius": radius,
                "period": float(period),
                "phase": float(ph),
            },
        }
        for c, ph in zip(centers, phases, strict=True)
    ]
    data["beacons"] = [{"position": (float(b[0]), float(b[1]))} for b in beacons]
    data["communication"]["range"] = comm
    data["ranging"]["rate"] = float(ranging_rate)
    data["faults"] = [
        f.model_dump(mode="python") if isinstance(f, FaultConfig) else dict(f) for f in faults
    ]
    scn = Scenario.from_dict(data, source=f"team_scenario({n_robots})")
    if overrides:
        scn = scn.with_overrides(dict(overrides))
    return scn


def _check_partners(start: np.ndarray, beacons: np.ndarray, comm: float) -> None:
    """Every robot: >= 3 partners in range and a path to a beacon (raise otherwise)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    from coopdiag.cooperation import neighbors

    a = beacons.shape[0]
    nodes = np.vstack([beacons, start])
    adj = sp.csr_matrix(neighbors(nodes, comm, sparse=True))
    deg = np.diff(adj.indptr)[a:]
    # beacons are known: join them all to beacon 0 for the path test
    link = adj.tolil()
    link[0, 1:a] = True
    _, lab = connected_components(link.tocsr(), directed=False)
    few = np.flatnonzero(deg < 3)
    cut = np.flatnonzero(lab[a:] != lab[0])
    if few.size or cut.size:
        bad = sorted(set(few.tolist()) | set(cut.tolist()))
        shown = ", ".join(str(int(r)) for r in bad[:10]) + (" ..." if len(bad) > 10 else "")
        raise NotLocalizableError(
            f"team_scenario: expected every robot to have >= 3 range partners within "
            f"comm_range = {comm:g} m and a path to a beacon at t = 0, but robots {shown} "
            f"({len(bad)} of {start.shape[0]}) do not; use a longer comm_range or a smaller "
            "beacon_spacing"
        )
