"""The typer application and what every command shares: consoles, progress, warnings,
the ``--out`` guard (no command here; they register themselves in the modules beside)."""

from __future__ import annotations

import re
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.markup import escape

if TYPE_CHECKING:  # the CLI imports the library lazily (start-up time); types only here
    from coopdiag.simulation.scenario import Scenario

__all__ = ["app", "app_help"]

_HELP = ("Cooperative fault diagnosis of multi-robot teams (UIO + fast adaptive fault "
         "estimation, cooperative localization).")


def app_help() -> str:
    """The top-level help: what coopdiag does and the robot kinds of the model registry."""
    from coopdiag.models.registry import robot_kind, robot_kind_names

    names = robot_kind_names()
    width = max(len(n) for n in names)
    rows = "\n".join(f"  {n:<{width}}  {robot_kind(n).description}" for n in names)
    # "\b": click keeps the paragraph's line breaks (one model per line, never re-wrapped)
    return f"{_HELP}\n\n\b\nRobot models (model = ... in scenario and team files):\n{rows}"


app = typer.Typer(
    name="coopdiag",
    help=_HELP,
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def _version_callback(value: bool) -> None:
    if value:
        print(f"coopdiag {version()}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", help="Print the version and exit.",
                                          callback=_version_callback, is_eager=True)] = False,
) -> None:
    """Cooperative fault diagnosis of multi-robot teams."""


def err_console() -> Console:
    return Console(stderr=True, highlight=False, soft_wrap=True)


#: Warnings printed by this invocation (each is printed once, not again after the run).
SHOWN: set[str] = set()


def warn(warnings: Sequence[str]) -> None:
    """Print each warning once; more than 3 differing only in the robot number as one."""
    groups: dict[str, list[str]] = {}
    for w in warnings:
        if w in SHOWN or w.split(": ", 1)[-1] in SHOWN:
            continue
        SHOWN.add(w)
        groups.setdefault(re.sub(r"\brobot \d+\b", "robot #", w), []).append(w)
    for same in groups.values():  # a few robots: each its own line; more: one line
        lines = same if len(same) <= 3 else [f"{same[0]} (and {len(same) - 1:,} more robots)"]
        for line in lines:
            err_console().print(f"coopdiag: warning: {line}", markup=False)


def version() -> str:
    from coopdiag._version import __version__

    return __version__


def command_line() -> list[str]:
    """This invocation, as the manifests record it."""
    return ["coopdiag", *sys.argv[1:]]


def is_tty() -> bool:
    try:
        return bool(sys.stdout.isatty())
    except (AttributeError, ValueError):
        return False


def console() -> Console:
    # Wide enough for the analysis tables when the output is captured (not a terminal).
    return Console(width=None if is_tty() else 110, highlight=False)


def heading(con: Console, text: str) -> None:
    con.print()
    con.print(escape(text), style="bold", markup=True)


@contextmanager
def progress_bar(enabled: bool) -> Iterator[Callable[[str, float], None]]:
    """Yield ``update(description, fraction)``; a rich progress bar only if ``enabled``."""
    if not enabled:
        yield lambda _desc, _frac: None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("{task.description:<34}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
        TimeElapsedColumn(), transient=True,
    ) as bar:
        task = bar.add_task("starting", total=1.0)

        def update(desc: str, frac: float) -> None:
            bar.update(task, description=desc, completed=min(max(frac, 0.0), 1.0))

        yield update


def load_scenario(path: Path, anchors: bool = True) -> Scenario:
    """The scenario argument (:func:`coopdiag.workflows.load_scenario`)."""
    from coopdiag.workflows.inputs import load_scenario as load

    return load(path, check_anchors=anchors)


def check_out(out: Path, output_set: Sequence[str] | None = None,
              resume_marker: str | None = None) -> None:
    """Refuse a bad --out now (:func:`coopdiag.workflows._checks.check_out` naming the flag);
    ``output_set``: the exact names of the command's set; ``resume_marker``: the file a
    folder the command adds to must hold (campaign.json)."""
    from coopdiag.workflows._checks import check_out as _check_out

    _check_out(out, output_set, resume_marker, name="--out")
