"""``coopdiag analyze``: parse, call :func:`coopdiag.workflows.analyze.analyze_scenario`,
print its tables."""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import numpy as np
import typer
from numpy.typing import ArrayLike
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from coopdiag._cli_guards import BadInputError
from coopdiag.cli._app import console, heading, load_scenario, version

if TYPE_CHECKING:
    from coopdiag.workflows.analyze import LocalizabilityAnalysis, ScenarioAnalysis

__all__ = ["analyze"]


def _modes_text(modes: ArrayLike) -> str:
    m = np.asarray(modes)
    if m.size == 0:
        return "none"
    parts = []
    for z in m:
        z = complex(z)
        parts.append(f"{z.real:.4g}" if abs(z.imag) < 1e-12 else f"{z.real:.4g}{z.imag:+.4g}j")
    return ", ".join(parts)


def _print_observability(con: Console, an: ScenarioAnalysis) -> None:
    lo, hi = an.phidot_range
    for g in an.groups:
        heading(con, f"Observability of {g.label}, robots {list(g.robots)}: rank of O "
                f"(worst case over phi_dot in [{lo:g}, {hi:g}] rad/s)")
        t = Table()
        t.add_column("outputs")
        t.add_column("rank O", justify="right")
        t.add_column("observable")
        t.add_column("unobservable modes")
        for s in g.output_sets:
            rep = s.observability
            mark = " (this scenario)" if s.name == an.outputs else ""
            t.add_row(escape(f"{s.name}{mark}: {s.description}"), f"{rep.min_rank} of {rep.n}",
                      "yes" if rep.observable_everywhere else "no",
                      escape(_modes_text(rep.worst.unobservable_modes)))
        con.print(t)
        sp = g.split
        heading(con, f"Subsystem split with the paper's outputs (Kalman decomposition "
                f"(5)-(8), {g.label}, phi_dot = 0)")
        t2 = Table()
        t2.add_column("part")
        t2.add_column("states")
        t2.add_column("observability")
        t2.add_row("x1, observable", escape("[" + ", ".join(sp.observable_states) + "]"),
                   f"rank {sp.observable_rank} of {sp.n_observable}")
        t2.add_row("x2, unobservable", escape("[" + ", ".join(sp.unobservable_states) + "]"),
                   escape(f"modes {_modes_text(sp.unobservable_modes)} "
                          "(integrators): cured by cooperative localization"))
        con.print(t2)


def _print_localizability(con: Console, loc: LocalizabilityAnalysis) -> None:
    n_b, n_p = loc.beacons.shape[0], loc.pairs.shape[0]
    heading(con, f"Localizability of the team at t = 0: {loc.n_robots} robots, {n_b} "
            f"beacons, {n_p} range equation{'s' if n_p != 1 else ''} within "
            f"{loc.range_m:g} m")
    t = Table()
    t.add_column("test")
    t.add_column("result")
    rep = loc.report
    if rep is None:
        t.add_row("rigorous", "not localizable: without beacons the ranges fix the team only "
                  "up to a rigid motion; add at least 3 non-collinear beacons")
        con.print(t)
        return
    rule = rep.paper_rule
    t.add_row("paper's rule (Algorithm 1 as printed)",
              escape(f"{'resolved' if rule.resolved else 'not resolved'} (branch "
                     f"{rule.branch}, u = {rule.unknowns}, e = {rule.equations})"))
    t.add_row("rigorous: equations / unknowns",
              f"{rep.n_equations} / {rep.n_unknowns} (2 per robot)")
    t.add_row("rigorous: range Jacobian rank", f"{rep.jacobian_rank} of {rep.n_unknowns}")
    t.add_row("rigorous: locally unique", "yes" if rep.locally_unique else "no")
    g = rep.globally_unique
    t.add_row("rigorous: globally unique (anchored rigidity)",
              "not decided (graph too large)" if g is None else ("yes" if g else "no"))
    for robot, why in rep.unlocalizable:
        t.add_row(f"robot {robot}: not localizable", escape(why))
    for robot in rep.ambiguous:
        t.add_row(f"robot {robot}: ambiguous", "a mirror image fits the ranges exactly")
    for robot in rep.near_degenerate_robots:
        t.add_row(f"robot {robot}: near-degenerate", "a mirror image nearly fits the ranges")
    con.print(t)
    for reason in rep.reasons:
        con.print(escape(f"  - {reason}"))


def _print_observers(con: Console, an: ScenarioAnalysis) -> None:
    for g in an.groups:
        heading(con, f"UIO (16)-(17) and FAFE (19)-(23) conditions, {g.label}")
        t = Table()
        t.add_column("condition")
        for s in g.output_sets:
            t.add_column(s.name, justify="center")
        conds = [s.observers for s in g.output_sets]
        keys: list[str] = []
        for c in conds:
            keys.extend(k for k in c.holds if k not in keys)
        for k in keys:
            t.add_row(escape(k), *[("[green]holds[/]" if c.holds[k] else "[red]fails[/]")
                                   if k in c.holds else "-" for c in conds])
        t.add_row("[bold]UIO exists[/]", *["yes" if c.uio_exists else "no" for c in conds])
        t.add_row("[bold]UIO + FAFE exist[/]",
                  *["yes" if c.fafe_exists else "no" for c in conds])
        con.print(t)
        for s in g.output_sets:
            c = s.observers
            if c.fafe_exists:
                con.print(escape(
                    f"  {s.name}: FAFE LMI feasible, margin {c.margin:.3g} (< 0: holds), "
                    f"eta {c.eta:.2g}, LMI solve time {c.solve_time:.3f} s "
                    f"(solver {c.values.get('solver', '?')})"
                ))
            for reason in c.reasons:
                con.print(escape(f"  {s.name}: {reason}"))


def analyze(
    scenario: Annotated[Path | None, typer.Argument(help="Scenario TOML file.")] = None,
    paper: Annotated[bool, typer.Option("--paper", help="Analyze the paper's scenario.")]
    = False,
) -> int:
    """Observability, subsystem split, localizability and UIO/FAFE existence of a scenario."""
    from coopdiag.simulation.scenario import Scenario
    from coopdiag.workflows.analyze import analyze_scenario

    if paper == (scenario is not None):
        raise BadInputError("analyze: give either a SCENARIO.toml or --paper (exactly one)")
    sc = Scenario.paper() if scenario is None else load_scenario(scenario, anchors=False)
    con = console()
    name = "the paper's scenario" if scenario is None else str(scenario)
    con.print(escape(f"coopdiag {version()} analyze: {name}"), style="bold")
    t0 = time.perf_counter()
    an = analyze_scenario(sc)
    _print_observability(con, an)
    _print_localizability(con, an.localizability)
    _print_observers(con, an)
    con.print(f"analysis took {time.perf_counter() - t0:.2f} s")
    return 0
