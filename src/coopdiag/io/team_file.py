"""Team files: read and validate the TOML that describes a recorded team (``docs/logs.md``)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from coopdiag.logs.team import TeamConfig

__all__ = ["load_team", "team_from_dict"]


def team_from_dict(data: Mapping[str, Any], *, source: str = "team file") -> TeamConfig:
    """Validate a mapping (parsed TOML) into a :class:`~coopdiag.logs.TeamConfig`.

    Raises
    ------
    ScenarioError
        Every problem at once, one line each (field, value received, what is allowed).
    """
    return TeamConfig.validated(data, source)


def load_team(path: str | os.PathLike[str]) -> TeamConfig:
    """Read and validate a team file.

    Parameters
    ----------
    path : path-like
        The TOML file.

    Returns
    -------
    TeamConfig

    Raises
    ------
    ScenarioError
        The file is missing or unreadable, not valid TOML, or fails validation (every
        problem listed).
    """
    from coopdiag._validation.config_files import parse_toml, read_config_text

    p = Path(path)
    text = read_config_text(p, "team")

    return team_from_dict(parse_toml(text, str(p)), source=str(p))
