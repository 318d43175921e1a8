"""``manifest.json``: what an output set holds, so that a mixed or damaged set is noticed.

Every output set published by :class:`~coopdiag.io.atomic.OutputTransaction` carries a
``manifest.json`` listing its files with their sizes and SHA-256 hashes, the command that
made it and the coopdiag version::

    {"format": "coopdiag-output-set/1", "command": ["coopdiag", "run", "a.toml"],
     "version": "0.1.0", "created": "2026-12-16T02:10:00Z",
     "files": {"metrics.json": {"size": 1234, "sha256": "..."}, ...}}

:func:`verify_file` checks one file against the manifest of its directory (``read_results``
calls it); :func:`verify_manifest` checks the whole set. A mismatch raises
:class:`~coopdiag.errors.IntegrityError` naming the file.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from coopdiag.errors import IntegrityError

__all__ = [
    "MANIFEST",
    "build_manifest",
    "file_sha256",
    "read_manifest",
    "verify_file",
    "verify_manifest",
]

#: File name of the manifest inside an output set.
MANIFEST = "manifest.json"
_FORMAT = "coopdiag-output-set/1"


def file_sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file's content (hex), read in 1 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def build_manifest(directory: str | os.PathLike[str], *, command: Sequence[str] = (),
                   version: str = "") -> dict[str, Any]:
    """The manifest of every file under ``directory`` (the manifest itself excluded).

    Parameters
    ----------
    directory : path-like
        The (staged) output set.
    command : sequence of str
        The command line that made it.
    version : str
        coopdiag version.

    Returns
    -------
    dict
        JSON-ready manifest (see the module docstring).
    """
    root = Path(directory)
    files = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        if p.is_file() and rel != MANIFEST:
            files[rel] = {"size": p.stat().st_size, "sha256": file_sha256(p)}
    return {
        "format": _FORMAT,
        "command": [str(c) for c in command],
        "version": version,
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "files": files,
    }


def read_manifest(directory: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The manifest of an output set, or None if the directory has none.

    Raises
    ------
    IntegrityError
        If ``manifest.json`` exists but is not a manifest (damaged, truncated).
    """
    p = Path(directory) / MANIFEST
    if not p.is_file():
        return None
    try:
        data = json.loads(p.read_text("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise IntegrityError(f"{p}: damaged manifest ({exc}); the output set cannot be "
                             "trusted, write it again") from None
    if not (isinstance(data, dict) and data.get("format") == _FORMAT
            and isinstance(data.get("files"), dict)):
        raise IntegrityError(f"{p}: not a coopdiag manifest (format {_FORMAT!r} expected); "
                             "write the output set again")
    return data


def _check(root: Path, rel: str, manifest: dict[str, Any]) -> None:
    f = root / rel
    entry = manifest["files"].get(rel)
    made = " ".join(manifest.get("command", [])) or "?"
    if entry is None:
        raise IntegrityError(f"{f}: not part of the output set in {root} (its manifest, "
                             f"written by `{made}`, does not list it)")
    if not f.is_file():
        raise IntegrityError(f"{f}: listed in the manifest but missing; run `{made}` again")
    size = f.stat().st_size
    if size != entry.get("size") or file_sha256(f) != entry.get("sha256"):
        raise IntegrityError(
            f"{f}: does not match its manifest (size {size:,} bytes, manifest "
            f"{entry.get('size')!r}, or another SHA-256): the file was changed or damaged "
            f"after `{made}` wrote it; run that command again"
        )


def verify_file(path: str | os.PathLike[str]) -> None:
    """Check one file against the manifest of its directory (no manifest: nothing to check).

    Parameters
    ----------
    path : path-like
        A file of an output set, e.g. ``out/demo/results.nc``.

    Raises
    ------
    IntegrityError
        If the manifest lists another size or hash for it, or does not list it.
    """
    p = Path(path)
    manifest = read_manifest(p.parent)
    if manifest is not None:
        _check(p.parent, p.name, manifest)


def verify_manifest(directory: str | os.PathLike[str]) -> dict[str, Any]:
    """Check every file of an output set against its manifest.

    Returns
    -------
    dict
        The manifest.

    Raises
    ------
    IntegrityError
        If there is no manifest, or a listed file is missing or differs.
    """
    root = Path(directory)
    manifest = read_manifest(root)
    if manifest is None:
        raise IntegrityError(f"{root}: no {MANIFEST}; not an output set written by coopdiag")
    for rel in manifest["files"]:
        _check(root, rel, manifest)
    return manifest
