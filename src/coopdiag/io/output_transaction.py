"""All-or-nothing output directories: stage a set of files, publish it as a whole (the
design, what is replaced and what is refused: :mod:`coopdiag.io.atomic`).

:class:`OutputTransaction` stages a set in a hidden directory beside the target and
publishes it with renames; :func:`publish` is the one entry point (stage with a callback,
publish with a manifest).
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import shutil
import socket
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from types import TracebackType

from coopdiag._validation import check_int
from coopdiag.errors import IntegrityError
from coopdiag.io.atomic_files import atomic_write_text

__all__ = ["SCAN_LIMIT", "OutputTransaction", "glob_escape", "publish"]

_STAGE_TAG = ".coopdiag-stage-"
_OLD_TAG = ".coopdiag-old-"
#: At most this many entries of an existing target are looked at before refusing it.
SCAN_LIMIT = 10_000
_FOREIGN_SHOWN = 6
# .<target>.coopdiag-stage-<pid>@<host>-<hex>
_OWNED = re.compile(r"^\.(?P<name>.*)\.coopdiag-(?P<kind>stage|old)-(?P<pid>\d+)@(?P<host>.*)"
                    r"-(?P<hex>[0-9a-f]{12})$")



class OutputTransaction:
    """Stage a set of output files and publish them all at once, or not at all.

    Parameters
    ----------
    target : path-like
        The output directory. It may exist (files are moved into it) or not (it is created,
        with its missing parents, at commit time).
    command : sequence of str, optional
        The command line recorded in ``manifest.json``.
    version : str
        The coopdiag version recorded in ``manifest.json``.
    replaceable : iterable of str
        The exact names of the command's output set (what an existing target without a
        manifest may hold).
    scan_limit : int
        At most this many entries of an existing target are looked at before it is
        refused (default :data:`SCAN_LIMIT`).

    Attributes
    ----------
    target : pathlib.Path
        The output directory.
    staging : pathlib.Path
        The hidden staging directory (beside ``target``) that writers write into, valid
        between entering and committing.

    Raises
    ------
    NotADirectoryError
        If ``target`` exists and is not a directory (raised on entering).

    Examples
    --------
    >>> with OutputTransaction("out/demo") as tx:          # doctest: +SKIP
    ...     atomic_write_text(tx.staging / "metrics.json", "{}")
    ...     # an exception here leaves out/demo untouched
    """

    def __init__(
        self,
        target: str | os.PathLike[str],
        *,
        command: Sequence[str] | None = None,
        version: str = "",
        replaceable: Iterable[str] = (),
        scan_limit: int = SCAN_LIMIT,
    ) -> None:
        self.scan_limit = check_int(scan_limit, "scan_limit", low=1, high=None)
        self.target = Path(target)
        self.command = None if command is None else [str(c) for c in command]
        self.version = version
        self.replaceable = tuple(replaceable)
        self._staging: Path | None = None
        self._created_parents: list[Path] = []
        self._done = False

    @property
    def staging(self) -> Path:
        """The staging directory (only while the transaction is open)."""
        if self._staging is None:
            raise RuntimeError("OutputTransaction: not open; use it in a `with` block")
        return self._staging

    def path(self, name: str) -> Path:
        """Return the staged path of output file ``name`` (relative, may contain '/').

        Parameters
        ----------
        name : str
            Relative file name inside the output directory.

        Returns
        -------
        pathlib.Path
            Where to write it now; it lands at ``target / name`` on commit.

        Raises
        ------
        ValueError
            If ``name`` is absolute or leaves the output directory.
        """
        rel = Path(name)
        if rel.is_absolute() or ".." in rel.parts or not rel.parts:
            raise ValueError(f"name: expected a relative path inside the output, got {name!r}")
        p = self.staging / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def _owned_name(self, parent: Path, kind: str) -> Path:
        name = self.target.absolute().name or "out"
        return parent / (f".{name}.coopdiag-{kind}-{os.getpid()}@{socket.gethostname()}-"
                         f"{secrets.token_hex(6)}")

    def _clean_stale(self, parent: Path) -> None:
        """Remove what crashed writers of this target left beside it (see the module)."""
        name = self.target.absolute().name or "out"
        me = socket.gethostname()
        from coopdiag.io.lock import pid_alive

        for p in sorted(parent.glob(f".{glob_escape(name)}.coopdiag-*")):
            m = _OWNED.match(p.name)
            if m is None or m["name"] != name or not p.is_dir():
                continue
            if m["host"] != me or pid_alive(int(m["pid"])):
                continue
            if m["kind"] == "old" and not self.target.exists():
                os.replace(p, self.target)  # the crash hit between the two renames
                continue
            shutil.rmtree(p, ignore_errors=True)

    def _foreign(self) -> list[str]:
        """Entries of the existing target that coopdiag did not write (at most a few).

        With a coopdiag ``manifest.json`` only the files it lists (unchanged: same size
        and SHA-256) and the folders holding them may be there. Without one, every entry
        must be a regular file at top level named like a file of this command's output set
        (``replaceable``: exact names). Anything else is foreign: a subfolder (even an
        empty one), a symlink, an unknown name, a ``manifest.json`` that is not
        coopdiag's. The scan stops after a few foreign entries or ``scan_limit``
        entries, and never enters a folder the manifest does not list.
        """
        from coopdiag.io.manifest import MANIFEST, read_manifest

        if self.target.is_symlink():
            raise IntegrityError(f"{self.target}: is a symbolic link; publishing would "
                                 "replace the link, not its folder: pass the folder itself "
                                 f"({self.target.resolve()})")
        if not self.target.is_dir():
            return []
        real = self.target.resolve()
        if real == Path(real.anchor):
            raise IntegrityError(f"{self.target}: is the root of the file system; choose a "
                                 "new or empty output directory")
        try:
            manifest = read_manifest(self.target)
        except IntegrityError:
            manifest = None  # not coopdiag's (or damaged): its manifest.json is foreign
        files: dict[str, dict[str, object] | None]
        if manifest is not None:
            files = {str(k): (v if isinstance(v, dict) else {})
                     for k, v in manifest["files"].items()}
            files[MANIFEST] = None
        else:
            files = {name: None for name in self.replaceable if "/" not in name}
        dirs = {"/".join(Path(k).parts[:i]) for k in files for i in range(1, len(Path(k).parts))}
        out: list[str] = []
        seen = 0
        stack = [("", self.target)]
        while stack and len(out) < _FOREIGN_SHOWN:
            prefix, d = stack.pop()
            try:
                entries = os.scandir(d)
            except OSError as exc:
                raise IntegrityError(f"{d}: cannot be read ({exc.strerror}), so coopdiag "
                                     "cannot tell whether replacing it would delete files "
                                     "it did not write; choose another output directory"
                                     ) from None
            with entries:
                for e in entries:
                    seen += 1
                    if seen > self.scan_limit:
                        out.append(f"... (more than {self.scan_limit:,} entries)")
                        return out
                    rel = prefix + e.name
                    try:
                        is_dir = e.is_dir(follow_symlinks=False)
                        is_file = e.is_file(follow_symlinks=False)
                    except OSError:
                        is_dir = is_file = False
                    if is_dir:
                        if rel in dirs:
                            stack.append((rel + "/", Path(e.path)))
                        else:
                            out.append(rel + "/")
                    elif not (is_file and rel in files):
                        out.append(rel)
                    elif not _unchanged(Path(e.path), files[rel]):
                        out.append(f"{rel} (changed since coopdiag wrote it)")
                    if len(out) >= _FOREIGN_SHOWN:
                        break
        return sorted(out)

    def check_replaceable(self) -> None:
        """Raise IntegrityError if the target holds entries coopdiag did not write."""
        foreign = self._foreign()
        if foreign:
            raise IntegrityError(
                f"{self.target}: holds files coopdiag did not write ({_shown(foreign)}); "
                "replacing the output set would delete them. Choose a new or empty output "
                "directory, or move them away"
            )

    def check_resumable(self, marker: str, own: Iterable[str] = ()) -> None:
        """Raise IntegrityError unless the target is missing, empty, or holds ``marker``.

        For a command that adds to its folder instead of replacing it (``campaign``:
        ``marker`` is ``campaign.json``): a folder without the marker is another command's
        output or the user's, and writing into it would mix the two. ``own``: names the
        command may have left before writing the marker (its lock file).
        """
        if self.target.is_symlink() or not self.target.is_dir():
            return
        if (self.target / marker).exists():
            return
        entries = []
        with os.scandir(self.target) as it:
            for e in it:
                if e.name not in own:
                    entries.append(e.name + ("/" if e.is_dir(follow_symlinks=False) else ""))
                if len(entries) >= _FOREIGN_SHOWN:
                    break
        if entries:
            from coopdiag.io.manifest import MANIFEST

            whose = ("another command's output set" if MANIFEST in entries
                     else "files of its own")
            raise IntegrityError(
                f"{self.target}: holds {whose} ({_shown(sorted(entries))}) and no {marker}; "
                "writing into it would mix them. Choose a new or empty output directory")

    def open(self) -> Path:
        """Create the staging directory (and missing parents of the target).

        Returns
        -------
        pathlib.Path
            The staging directory.

        Raises
        ------
        NotADirectoryError
            If the target, or one of its parents, exists and is not a directory.
        IntegrityError
            If the target holds files that are not part of an output set.
        """
        if self._staging is not None:
            return self._staging
        target = self.target
        if target.exists() and not target.is_dir():
            raise NotADirectoryError(
                f"{target}: expected an output directory, but a file of that name exists"
            )
        parent = target.absolute().parent
        missing: list[Path] = []
        p = parent
        while not p.exists():
            missing.append(p)
            p = p.parent
        if not p.is_dir():
            raise NotADirectoryError(f"{p}: expected a directory, but it is a file")
        here = Path.cwd().resolve()
        if target.exists() and (here == target.resolve() or target.resolve() in here.parents):
            raise IntegrityError(f"{target}: is (or contains) the current directory, which a "
                                 "new output set cannot replace; choose a directory below it")
        if not missing:
            self._clean_stale(parent)
        self.check_replaceable()
        for d in reversed(missing):
            d.mkdir(mode=0o777)
            self._created_parents.append(d)
        for _ in range(100):
            candidate = self._owned_name(parent, "stage")
            try:
                candidate.mkdir(mode=0o777)
            except FileExistsError:
                continue
            self._staging = candidate
            return candidate
        raise FileExistsError(f"could not create a staging directory in {parent}")

    def commit(self) -> Path:
        """Write the manifest (with a command) and publish the staged set as a whole.

        Returns
        -------
        pathlib.Path
            The target directory.

        Raises
        ------
        RuntimeError
            If the transaction is not open or already finished.
        IntegrityError
            If files that are not part of an output set appeared in the target meanwhile.
        """
        if self._done or self._staging is None:
            raise RuntimeError("OutputTransaction.commit: the transaction is not open")
        staging = self._staging
        if self.command is not None:
            import json

            from coopdiag.io.manifest import MANIFEST, build_manifest

            record = build_manifest(staging, command=self.command, version=self.version)
            atomic_write_text(staging / MANIFEST, json.dumps(record, indent=2) + "\n")
        if not self.target.exists():
            os.replace(staging, self.target)
        else:
            self.check_replaceable()
            old = self._owned_name(staging.parent, "old")
            os.replace(self.target, old)
            try:
                os.replace(staging, self.target)
            except BaseException:
                os.replace(old, self.target)
                raise
            shutil.rmtree(old, ignore_errors=True)
        self._done = True
        self._staging = None
        self._created_parents.clear()
        return self.target

    def abort(self) -> None:
        """Discard the staged files and any parent directory this transaction created."""
        if self._staging is not None:
            shutil.rmtree(self._staging, ignore_errors=True)
        self._staging = None
        for d in reversed(self._created_parents):
            with contextlib.suppress(OSError):
                d.rmdir()
        self._created_parents.clear()
        self._done = True

    def __enter__(self) -> OutputTransaction:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            try:
                self.commit()
            except BaseException:
                self.abort()
                raise
        else:
            self.abort()


def _shown(names: Sequence[str]) -> str:
    """At most five names, comma-separated, "..." if there are more."""
    return ", ".join(names[:5]) + (", ..." if len(names) > 5 else "")


def _unchanged(path: Path, entry: dict[str, object] | None) -> bool:
    """True if ``path`` matches its manifest ``entry`` (None: nothing to compare)."""
    from coopdiag.io.manifest import file_sha256

    if entry is None:
        return True
    try:
        return bool(path.stat().st_size == entry.get("size")
                    and file_sha256(path) == entry.get("sha256"))
    except OSError:
        return False


def glob_escape(name: str) -> str:
    """``name`` with the glob metacharacters ``*?[`` escaped (for :meth:`Path.glob`)."""
    return re.sub(r"([*?[])", r"[\1]", name)


def publish(
    target: str | os.PathLike[str],
    stage: Callable[[Callable[[str], Path]], None],
    *,
    command: Sequence[str],
    version: str,
    replaceable: Iterable[str] = (),
) -> tuple[str, ...]:
    """Write an output set into ``target`` as a whole, with its manifest.

    Parameters
    ----------
    target : path-like
        The output directory (see :class:`OutputTransaction` for an existing one).
    stage : callable
        ``stage(path)`` writes the set: ``path(name)`` returns where to write file ``name``.
        An exception in it leaves ``target`` as it was.
    command : sequence of str
        The command line, recorded in the manifest.
    version : str
        coopdiag version, recorded in the manifest.
    replaceable : iterable of str
        Exact top-level file names an existing target without a manifest may hold.

    Returns
    -------
    tuple of str
        The files of the published set (relative names, the manifest last).

    Raises
    ------
    IntegrityError
        If ``target`` holds files that are not part of an output set.
    NotADirectoryError
        If ``target`` exists and is not a directory.
    """
    from coopdiag.io.manifest import MANIFEST

    with OutputTransaction(target, command=command, version=version,
                           replaceable=replaceable) as tx:
        stage(tx.path)
        files = [p.relative_to(tx.staging).as_posix() for p in sorted(tx.staging.rglob("*"))
                 if p.is_file()]
    return (*files, MANIFEST)
