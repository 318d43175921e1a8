"""The inputs of the commands: a scenario file read, validated and its beacons checked."""

from __future__ import annotations

import os

import numpy as np

from coopdiag.errors import DegenerateGeometryError, ScenarioError
from coopdiag.simulation.scenario import Scenario
from coopdiag.workflows._checks import check_path

__all__ = ["load_scenario"]


def load_scenario(path: str | os.PathLike[str], *, check_anchors: bool = True) -> Scenario:
    """Read and validate a scenario file; with ``check_anchors``, refuse its beacons' geometry.

    Parameters
    ----------
    path : path-like
        The scenario TOML file.
    check_anchors : bool
        Refuse beacons that are coincident or collinear
        (:func:`coopdiag.analysis.localizability.check_anchor_geometry`), naming the file;
        ``coopdiag analyze`` reads a scenario without this check (it reports
        localizability instead).

    Returns
    -------
    Scenario

    Raises
    ------
    ArgumentError
        ``path`` is not a path (a str or ``os.PathLike``).
    ScenarioError
        No such file, a directory, invalid TOML or content (every problem listed), or
        degenerate beacons.
    """
    p = check_path(path, "path")
    if not p.exists():
        raise ScenarioError(f"{p}: no such scenario file")
    if p.is_dir():
        raise ScenarioError(f"{p}: is a directory, expected a scenario TOML file")
    sc = Scenario.from_toml(p)
    if check_anchors and sc.beacons:
        from coopdiag.analysis.localizability import check_anchor_geometry

        try:
            check_anchor_geometry(np.array([b.position for b in sc.beacons], dtype=float))
        except DegenerateGeometryError as exc:
            raise ScenarioError(f"{p}: beacons: {str(exc).removeprefix('anchors: ')}"
                                ) from None
    return sc
