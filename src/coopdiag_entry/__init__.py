"""The ``coopdiag`` console entry point: Ctrl-C handled before any heavy import.

A package of its own, outside :mod:`coopdiag`, because importing ``coopdiag`` itself
(numpy, scipy, xarray, ...) takes a second or more; a Ctrl-C
then would print a ``KeyboardInterrupt`` traceback. :func:`main` installs a handler first
that prints the one line and exits with status 130, then imports and runs the CLI, whose
own handling (:func:`coopdiag.cli.main`) takes over.
"""

from __future__ import annotations

import os
import signal
import sys
from types import FrameType

__all__ = ["main"]

INTERRUPTED = "coopdiag: interrupted (an unfinished output set is discarded)"


def _interrupted_while_starting(signum: int, frame: FrameType | None) -> None:
    sys.stderr.write(INTERRUPTED + "\n")
    sys.stderr.flush()
    os._exit(130)  # nothing is written yet; no cleanup to run


def main() -> int:
    """Run ``coopdiag`` (see :func:`coopdiag.cli.main`); return its exit status."""
    previous = signal.signal(signal.SIGINT, _interrupted_while_starting)
    from coopdiag.cli import main as cli_main

    signal.signal(signal.SIGINT, previous)
    return cli_main()


if __name__ == "__main__":
    sys.exit(main())
