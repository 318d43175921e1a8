"""The ``coopdiag`` command line (docs/outputs.md): ``demo``, ``run``, ``analyze``, ``campaign``,
``diagnose`` (and the live commands of :mod:`coopdiag.cli_live`).

The command line only parses its arguments, calls the library (the workflows of
:mod:`coopdiag.workflows`, docs/architecture.md) and prints: one module per command group
(``simulate``: ``demo``, ``run``; ``analyze``; ``campaign``; ``diagnose``), what they
share in ``_app``. ``main(argv)`` returns the exit status:

* 0 on success;
* 2 on bad input, with the reason (one line; a scenario file with several problems gets one
  line per problem): a usage error, a missing or unreadable file, an invalid scenario
  (:class:`~coopdiag.errors.ScenarioError`), any coopdiag error that is a ``ValueError``
  (e.g. :class:`~coopdiag.errors.DimensionError`, :class:`~coopdiag.errors.UIOConditionError`)
  and a certified-infeasible observer design (:class:`~coopdiag.errors.InfeasibleLMIError`:
  the scenario's observer parameters admit no design). Nothing is written then.
* 1 on an internal failure (any other exception), with the traceback and a one-line reason.
* 130 on Ctrl-C, with one line (for a campaign: how many runs are saved), no traceback.

Before any work ``run`` and ``campaign`` estimate the memory and time a run needs
(:func:`coopdiag.simulation.limits.estimate_run`) and refuse (exit 2, with the estimate
and the limit) above ``--max-memory`` / ``--max-time`` / ``--max-runs``. Settings that make
a run meaningless are printed as warnings.

Progress bars are shown only when standard output is a terminal. ``demo`` and ``run`` print
every warning of the report (the ``warnings`` of ``metrics.json``) on standard error, one
line each, ``coopdiag: warning: <run>: <text>``.
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Sequence

import typer
from rich.console import Console

from coopdiag._cli_guards import BadInputError, InterruptedRunError
from coopdiag._cli_guards import default_out as _default_out
from coopdiag.cli import analyze, campaign, diagnose, simulate
from coopdiag.cli._app import SHOWN as _SHOWN
from coopdiag.cli._app import app, app_help
from coopdiag.cli._app import warn as _warn
from coopdiag.cli_live import register as _register_live
from coopdiag.errors import is_input_error

__all__ = ["_SHOWN", "_default_out", "_warn", "app", "main"]

# the command modules' functions, in the order of --help (coopdiag.cli.<module> stays the
# module: a test can patch it)
for _command in (simulate.demo, simulate.run, analyze.analyze, campaign.campaign,
                 diagnose.diagnose):
    app.command()(_command)
_register_live(app)  # agent, monitor, live, router (coopdiag.cli_live)


def _is_bad_input(exc: BaseException) -> bool:
    return isinstance(exc, BadInputError) or is_input_error(exc)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status (0 ok, 2 bad input, 1 internal failure).

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    _SHOWN.clear()
    app.info.help = app_help()  # the registry may have grown since import
    err = Console(stderr=True, highlight=False, soft_wrap=True)
    try:
        rv = app(args=args, prog_name="coopdiag", standalone_mode=False)
    except typer.Exit as exc:
        return int(exc.exit_code)
    except typer.TyperException as exc:  # usage errors (exit_code 2) and the like
        show = getattr(exc, "show", None)
        if callable(show):
            show()
        else:
            err.print(f"coopdiag: error: {exc.format_message()}", markup=False)
        return int(exc.exit_code)
    except InterruptedRunError as exc:
        err.print(f"coopdiag: {exc}", markup=False)
        return 130
    except (typer.Abort, KeyboardInterrupt):
        err.print("coopdiag: interrupted (an unfinished output set is discarded)", markup=False)
        return 130
    except Exception as exc:
        if _is_bad_input(exc):
            err.print(f"coopdiag: error: {exc}", markup=False)
            return 2
        err.print(traceback.format_exc().rstrip(), markup=False)
        msg = str(exc).splitlines()[0] if str(exc) else ""
        err.print(f"coopdiag: internal error: {type(exc).__name__}: {msg}", markup=False)
        return 1
    if isinstance(rv, int) and not isinstance(rv, bool):
        if rv == 130:  # click turned a KeyboardInterrupt into this status, silently
            err.print("coopdiag: interrupted (an unfinished output set is discarded)",
                      markup=False)
        return rv
    return 0
