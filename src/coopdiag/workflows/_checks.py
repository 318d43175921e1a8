"""The workflows' argument checks, done before any work (a bad ``out`` is refused before a
possibly long simulation, not after it).

Each raises a :class:`~coopdiag.errors.CoopdiagError` naming the argument, what is wrong
and what to do: :class:`~coopdiag.errors.ArgumentError` for an argument of the wrong type
or an unusable path, :class:`~coopdiag.errors.IntegrityError` for an output folder that
holds files coopdiag did not write. The command line calls the same checks with its flag
as the name (``--out``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from coopdiag.errors import ArgumentError
from coopdiag.simulation.scenario import Scenario

__all__ = ["check_out", "check_path", "check_record", "check_runs", "check_scenario"]


def check_scenario(value: object, name: str = "scenario") -> Scenario:
    """``value`` if it is a :class:`Scenario`, else an ArgumentError saying how to get one."""
    if isinstance(value, Scenario):
        return value
    hint = (f"; read the file with coopdiag.workflows.load_scenario({str(value)!r})"
            if isinstance(value, (str, os.PathLike)) else "")
    raise ArgumentError(f"{name}: expected a coopdiag Scenario (load_scenario(path), "
                        f"Scenario.paper()), received {type(value).__name__}{hint}")


def check_path(value: object, name: str) -> Path:
    """``value`` as a Path: a ``str`` or ``os.PathLike`` (not a number, not None)."""
    if isinstance(value, (str, os.PathLike)) and str(value):
        return Path(value)
    raise ArgumentError(f"{name}: expected a path (str or pathlib.Path), received "
                        f"{type(value).__name__} {value!r}")


def check_runs(runs: object) -> dict[str, Scenario]:
    """``runs`` of :func:`~coopdiag.workflows.run_and_write`: a non-empty mapping of str
    labels to Scenarios."""
    if not isinstance(runs, Mapping):
        raise ArgumentError(f"runs: expected a mapping of labels to Scenarios ({{'': "
                            f"scenario}} for one run), received {type(runs).__name__}")
    if not runs:
        raise ArgumentError("runs: expected at least one run ({'': scenario}), received an "
                            "empty mapping")
    out: dict[str, Scenario] = {}
    for label, sc in runs.items():
        if not isinstance(label, str):
            raise ArgumentError(f"runs: expected str labels, received {label!r}")
        out[label] = check_scenario(sc, f"runs[{label!r}]")
    return out


def check_out(out: str | os.PathLike[str], output_set: Sequence[str] | None = None,
              resume_marker: str | None = None, *, name: str = "out") -> Path:
    """Refuse an output directory the command could not publish into, before any work.

    Parameters
    ----------
    out : path-like
        The output directory (may not exist yet).
    output_set : sequence of str, optional
        The exact names of the command's output set: an existing ``out`` may hold only
        them (or a coopdiag output set with its manifest).
    resume_marker : str, optional
        For a command that adds to its folder (``campaign.json``): an existing ``out``
        must be empty or hold this file.
    name : str
        The argument's name in the messages (``"--out"`` on the command line).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ArgumentError
        ``out`` is a file, under a file, or not writable.
    IntegrityError
        ``out`` holds files coopdiag did not write (or another command's folder).
    """
    out = check_path(out, name)
    if output_set is not None or resume_marker is not None:
        from coopdiag.io.atomic import OutputTransaction
        from coopdiag.io.lock import LOCK_NAME

        if out.is_dir():
            check = OutputTransaction(out, replaceable=output_set or ())
            if output_set is not None:
                check.check_replaceable()
            if resume_marker is not None:
                check.check_resumable(resume_marker, own=(LOCK_NAME,))
    if out.exists() and not out.is_dir():
        raise ArgumentError(f"{name} {out}: exists and is not a directory; choose a "
                            "directory")
    p = out.absolute().parent
    while not p.exists():
        p = p.parent
    if not p.is_dir():
        raise ArgumentError(f"{name} {out}: {p} is a file, not a directory")
    for d in (p, out) if out.is_dir() else (p,):
        if not os.access(d, os.W_OK | os.X_OK):
            raise ArgumentError(f"{name} {out}: no permission to write in {d}; choose "
                                "another directory")
    from coopdiag.io.atomic import _create_temp_file

    try:  # access() can say yes on a read-only mount or to root: try it
        _create_temp_file(p, "write-test").unlink()
    except OSError as exc:
        raise ArgumentError(f"{name} {out}: cannot write in {p} ({exc.strerror}); choose "
                            "another directory") from None
    return out


def check_record(record: str | os.PathLike[str], runs: Mapping[str, Scenario], *,
                 name: str = "record") -> Path:
    """The recording folder of ``run_and_write``: new, writable, and a run labelled ``""``."""
    if "" not in runs:
        raise ArgumentError(f"{name}: records the run labelled '' (one run: {{'': "
                            f"scenario}}), but runs has the labels {sorted(runs)}; pass one "
                            f"run labelled '' or {name}=None")
    path = check_path(record, name)
    if path.exists() or path.is_symlink():
        raise ArgumentError(f"{name} {path}: exists; a recording goes into a new folder: "
                            "choose a new path or remove it")
    return check_out(path, name=name)
