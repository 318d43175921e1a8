"""Input guards of the command line: limits, seeds, output names (no typer/rich here).

Everything here raises :class:`BadInputError` (exit status 2) with one line that says what
is wrong and which option changes it.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING

from coopdiag.workflows.campaign import MAX_RUNS

if TYPE_CHECKING:
    from coopdiag.simulation.scenario import Scenario

__all__ = [
    "MAX_MEMORY",
    "MAX_RUNS",
    "MAX_TIME",
    "BadInputError",
    "InterruptedRunError",
    "check_limits",
    "check_seed",
    "default_out",
    "parse_amount",
]


class BadInputError(Exception):
    """A problem with the command's input (exit status 2)."""


class InterruptedRunError(Exception):
    """Ctrl-C, with the one line to print (exit status 130)."""


#: Default limits of one command (raise them with the options of the same names).
MAX_MEMORY = "8GB"
MAX_TIME = "6h"
_UNITS: dict[str, float] = {"": 1, "b": 1, "kb": 1e3, "mb": 1e6, "gb": 1e9, "tb": 1e12,
                            "kib": 2**10, "mib": 2**20, "gib": 2**30, "tib": 2**40}
_TIME_UNITS: dict[str, float] = {"": 1, "s": 1, "min": 60, "m": 60, "h": 3600, "d": 86400}


def parse_amount(text: str, units: dict[str, float], option: str) -> float:
    """``"8GB"`` / ``"6h"`` / ``"1e9"`` in base units (bytes, seconds) by ``units``."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:e[0-9]+)?)\s*([a-z]*)\s*", text.lower())
    if m is None or m[2] not in units:
        raise BadInputError(f"{option} {text!r}: expected a number with a unit "
                            f"({', '.join(u for u in units if u)}), e.g. "
                            f"{'16GB' if 'gb' in units else '2h'}")
    return float(m[1]) * units[m[2]]


def default_out(scenario: Path, suffix: str = "") -> Path:
    """``out/<scenario name><suffix>``, the name made safe: never a path outside out/."""
    name = re.sub(r"[^A-Za-z0-9_.-]", "_", scenario.stem).lstrip(".") or "scenario"
    return Path("out") / f"{name}{suffix}"


def check_seed(seed: int | None) -> None:
    """``--seed``: :func:`coopdiag._validation.check_seed` naming the flag (None: the
    scenario's seed); raises its ArgumentError (exit status 2)."""
    from coopdiag._validation import check_seed as _check_seed

    if seed is not None:
        _check_seed(seed, "--seed")


def check_limits(sc: Scenario, *, runs: int = 1, workers: int = 1, max_memory: str = MAX_MEMORY,
                 max_time: str = MAX_TIME, stream: bool | None = None) -> tuple[str, ...]:
    """Refuse (exit 2) a scenario whose estimate exceeds the limits; return its warnings.

    ``runs`` runs go ``workers`` at a time: memory is one run's times the runs at once,
    time one run's times the rounds. ``stream``: the run streams its series to disk
    (``run --stream``; its memory estimate is one chunk's); False: it could (a refusal
    on memory says whether ``--stream`` would fit); None: it cannot (a campaign).
    """
    from coopdiag.simulation.limits import (
        estimate_run,
        format_bytes,
        format_seconds,
        scenario_warnings,
    )

    mem = parse_amount(max_memory, _UNITS, "--max-memory")
    sec = parse_amount(max_time, _TIME_UNITS, "--max-time")
    est = estimate_run(sc, stream=bool(stream))
    parallel = max(1, min(workers, runs))
    total_mem = est.memory_bytes * parallel
    total_time = est.seconds * -(-runs // parallel)
    if total_mem > mem:
        hint = ""
        if stream is False:
            streamed = estimate_run(sc, stream=True).memory_bytes
            if streamed <= mem:
                hint = (f", or pass --stream (the series go to disk in chunks: about "
                        f"{format_bytes(streamed)})")
        raise BadInputError(f"needs {format_bytes(total_mem)} of memory ({est.describe()}"
                            f"{', streamed' if stream else ''}"
                            f"{f', {parallel} at once' if parallel > 1 else ''}); the limit is "
                            f"{format_bytes(mem)}: {est.memory_advice}{hint}, or pass "
                            "--max-memory")
    if total_time > sec:
        raise BadInputError(f"needs about {format_seconds(total_time)} ({est.describe()}"
                            f"{f', {runs:,} runs on {parallel} workers' if runs > 1 else ''}); "
                            f"the limit is {format_seconds(sec)}: {est.time_advice}, or pass "
                            "--max-time to allow it")
    return scenario_warnings(sc)
