"""Atomic file writes and all-or-nothing output directories.

A run of ``coopdiag demo`` or ``coopdiag run`` writes a *set* of files (``results.nc``,
``metrics.json``, figures, ``report.html``). A crash half-way must not leave a half-written
or a mixed set behind, so:

* :func:`atomic_write_bytes` / :func:`atomic_write_text` / :func:`atomic_path` write one
  file under a temporary name in the destination's own directory and ``os.replace`` it over
  the destination (atomic on POSIX when both are on one file system, which they are).
* :class:`OutputTransaction` stages a whole output set in a new hidden directory created
  beside the target directory (its name carries the writer's pid and host). On success
  (:meth:`~OutputTransaction.commit`) it writes the set's ``manifest.json``
  (:mod:`coopdiag.io.manifest`: files, sizes, SHA-256, the command) and publishes the set
  as a whole: a target that did not exist is created by renaming the staging directory; an
  existing target is renamed aside, the staging directory renamed into its place, and only
  then is the old set deleted. The old set is never mixed with the new one, and its files
  that the new run does not make are gone with it. On failure
  (:meth:`~OutputTransaction.abort`, or an exception in the ``with`` block) the staging
  directory and any parent directories the transaction created are removed: nothing is
  written.
* An existing target is replaced only if it is an output set: every file in it is listed
  in its coopdiag manifest and unchanged, or (sets written before manifests) it holds only
  regular top-level files with the exact ``replaceable`` names of the command's set (no
  subfolders, no other names, no symlink; see
  :meth:`~coopdiag.io.output_transaction.OutputTransaction._foreign`).
  Anything else raises :class:`~coopdiag.errors.IntegrityError` on opening, before any
  work: coopdiag never deletes a file it did not write.
* Staging and set-aside directories left by a crashed writer (its pid gone on this host)
  are removed on the next opening; a target lost between the two renames is restored from
  its set-aside copy.
* :func:`publish` is the one entry point: stage files with a callback, publish with a
  manifest. ``run``, ``demo`` and ``diagnose`` write through it.

Temporary files and directories are created with modes ``0o666`` / ``0o777`` filtered by
the process umask, so the committed outputs have ordinary permissions.

The two jobs live in their own modules and are re-exported here: one file's atomic write
in :mod:`coopdiag.io.atomic_files`, an output set's transaction in
:mod:`coopdiag.io.output_transaction`.
"""

from __future__ import annotations

from coopdiag.io.atomic_files import (
    atomic_path,
    atomic_write_bytes,
    atomic_write_text,
    create_temp_file,
)
from coopdiag.io.output_transaction import SCAN_LIMIT as SCAN_LIMIT
from coopdiag.io.output_transaction import OutputTransaction, publish
from coopdiag.io.output_transaction import glob_escape as glob_escape

__all__ = [
    "OutputTransaction",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_text",
    "publish",
]

#: The old private name, still used by ``coopdiag.cli``'s write test.
_create_temp_file = create_temp_file
