"""Configuration files (scenario, team): read one bounded, regular text file and parse its
TOML, every problem a :class:`~coopdiag.errors.ScenarioError` naming the file."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

__all__ = ["MAX_CONFIG_BYTES", "MAX_TOML_DEPTH", "parse_toml", "read_config_text"]

#: Deepest nesting of tables/arrays a configuration file may have (a scenario needs 4).
MAX_TOML_DEPTH = 32
#: Largest configuration file (scenario, team) :func:`read_config_text` reads (bytes).
MAX_CONFIG_BYTES = 8 * 2**20


def read_config_text(path: str | os.PathLike[str], what: str,
                     limit: int | None = None) -> str:
    """The UTF-8 text of the configuration file ``path`` (a scenario or a team file).

    The one reader of user configuration files. Only a regular file is read (a device
    such as ``/dev/zero``, a pipe or a socket is refused without reading it: its size is
    unknown and it may never end; the file is opened non-blocking, so a FIFO without a
    writer does not hang), and never more than ``limit + 1`` bytes, whatever ``stat``
    says.

    Parameters
    ----------
    path : path-like
        The file.
    what : str
        What the file is, for messages ("scenario", "team").
    limit : int, optional
        Largest size in bytes; default :data:`MAX_CONFIG_BYTES`.

    Returns
    -------
    str
        The text, a leading byte-order mark kept (:func:`parse_toml` strips it).

    Raises
    ------
    ScenarioError
        Missing, unreadable, not a regular file, too large, binary (NUL bytes) or not
        UTF-8; one line naming the file and the fix.
    """
    import stat

    from coopdiag.errors import ScenarioError

    p = Path(path)
    cap = MAX_CONFIG_BYTES if limit is None else int(limit)
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except IsADirectoryError:
        raise ScenarioError(f"{p}: is a directory, expected a {what} TOML file") from None
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read the {what} file ({exc.strerror})") from None
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise ScenarioError(f"{p}: is a directory, expected a {what} TOML file")
        if not stat.S_ISREG(mode):
            kind = ("a character device" if stat.S_ISCHR(mode) else "a block device"
                    if stat.S_ISBLK(mode) else "a pipe" if stat.S_ISFIFO(mode) else
                    "a socket" if stat.S_ISSOCK(mode) else "not a regular file")
            raise ScenarioError(f"{p}: is {kind}, not a regular file; give the {what} as a "
                                "TOML file saved on disk")
        with os.fdopen(fd, "rb", closefd=False) as fh:
            raw = fh.read(cap + 1)
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read the {what} file ({exc.strerror})") from None
    finally:
        os.close(fd)
    if len(raw) > cap:
        raise ScenarioError(f"{p}: more than {cap:,} bytes; a {what} file is at most "
                            f"{cap:,} bytes")
    if b"\x00" in raw:
        raise ScenarioError(f"{p}: a binary file (NUL bytes), expected TOML text")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{p}: not UTF-8 text (byte {exc.start}); save the file as "
                            "UTF-8") from None


def parse_toml(text: str, where: str) -> dict[str, Any]:
    """Parse configuration TOML ``text`` of file ``where``, with clear errors.

    A leading UTF-8 byte-order mark is accepted (stripped). Nesting deeper than
    :data:`MAX_TOML_DEPTH` (e.g. a ``[a.a.a...]`` header of 1000 parts) is refused before
    any validation walks it.

    Raises
    ------
    ScenarioError
        If the text is not TOML or is nested too deeply.
    """
    import tomllib

    from coopdiag.errors import ScenarioError

    try:
        data = tomllib.loads(text.removeprefix("\ufeff"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where}: not valid TOML: {exc}") from None
    except RecursionError:
        data = None
    stack: list[tuple[Any, int]] = [(data, 1)]
    while data is not None and stack:
        node, depth = stack.pop()
        if depth > MAX_TOML_DEPTH:
            data = None
            break
        children = node.values() if isinstance(node, dict) else node if isinstance(
            node, list) else ()
        stack.extend((c, depth + 1) for c in children if isinstance(c, (dict, list)))
    if not isinstance(data, dict):
        raise ScenarioError(f"{where}: nested too deeply (tables or arrays more than "
                            f"{MAX_TOML_DEPTH} levels deep); a scenario needs at most 4")
    return data
