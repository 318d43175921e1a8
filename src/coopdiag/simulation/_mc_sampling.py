"""The runs of a Monte-Carlo campaign: how faults are drawn (:class:`FaultSampling`), one
run (:class:`RunSpec`) and the draw (:func:`sample_runs`); see
:mod:`coopdiag.simulation.montecarlo`.

Run ``i`` of a campaign with seed ``s`` draws from ``SeedSequence([s, i])``, so a run's
fault and noise do not depend on how many runs the campaign has: growing a campaign from
100 to 1000 runs keeps the first 100.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from coopdiag._validation import check_choice, check_int, check_interval, check_number, check_seed
from coopdiag.diagnosis.fault_kinds import fault_kind_names
from coopdiag.errors import ArgumentError

__all__ = ["FaultSampling", "RunSpec", "sample_runs"]


@dataclass(frozen=True)
class FaultSampling:
    """How a campaign draws the fault of each run.

    Parameters
    ----------
    fault_free_share : float
        Probability that a run has no fault, in [0, 1].
    robots : tuple of int, optional
        Robots a fault may hit (0-based); None = every robot.
    actuators : tuple of int, optional
        Actuators a fault may hit (0-based); None = every actuator.
    magnitude : (float, float)
        Range of the fault size |f| (N m), drawn uniformly; the sign is random.
    onset_fraction : (float, float)
        Range of the onset time as a fraction of the run's duration.
    kinds : tuple of str
        Fault kinds to draw from uniformly: names of the fault-kind registry
        (:func:`coopdiag.diagnosis.fault_kinds.fault_kind_names`: ``"abrupt"``,
        ``"ramp"``, ``"intermittent"`` or one registered since).

    Raises
    ------
    ArgumentError
        Every bad field at once, each named (``FaultSampling.magnitude: ...``): a value of
        the wrong type or out of range. ``robots`` / ``actuators`` beyond the team are
        refused by :func:`sample_runs`, which knows the team.
    """

    fault_free_share: float = 0.2
    robots: tuple[int, ...] | None = None
    actuators: tuple[int, ...] | None = None
    magnitude: tuple[float, float] = (2.0, 8.0)
    onset_fraction: tuple[float, float] = (0.3, 0.6)
    kinds: tuple[str, ...] = ("abrupt",)

    def __post_init__(self) -> None:
        f = "FaultSampling."
        problems: list[str] = []
        checks: list[Callable[[], object]] = [
            lambda: check_number(self.fault_free_share, f + "fault_free_share", low=0.0,
                                 high=1.0),
            lambda: check_interval(self.magnitude, f + "magnitude", low=0.0, low_open=True),
            lambda: check_interval(self.onset_fraction, f + "onset_fraction", low=0.0,
                                   high=1.0, high_open=True),
            lambda: _check_indices(self.robots, f + "robots"),
            lambda: _check_indices(self.actuators, f + "actuators"),
            lambda: _check_kinds(self.kinds, f + "kinds"),
        ]
        for check in checks:
            try:
                check()
            except ArgumentError as exc:
                problems.append(str(exc))
        if problems:
            raise ArgumentError("; ".join(problems))


def _check_indices(value: object, name: str) -> None:
    """None, or a non-empty tuple of indices >= 0 (their upper bound: :func:`sample_runs`)."""
    if value is None:
        return
    if not isinstance(value, (tuple, list)) or not value:
        raise ArgumentError(f"{name}: expected None (every one) or a non-empty tuple of "
                            f"0-based indices, received {value!r}")
    for i, v in enumerate(value):
        check_int(v, f"{name}[{i}]", low=0)


def _check_kinds(value: object, name: str) -> None:
    if not isinstance(value, (tuple, list)) or not value:
        raise ArgumentError(f"{name}: expected a non-empty tuple of fault kinds (some of "
                            f"{fault_kind_names()}), received {value!r}")
    known = fault_kind_names()
    for i, v in enumerate(value):
        check_choice(v, f"{name}[{i}]", known)


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign.

    Attributes
    ----------
    run_id : int
        Index of the run in the campaign.
    seed : int
        Seed of the run's simulation.
    robot, actuator : int or None
        Faulty robot and actuator (0-based); None for a fault-free run.
    magnitude : float
        Signed fault size (0 for a fault-free run).
    onset : float
        Fault onset time (s); NaN for a fault-free run.
    kind : str or None
        Fault kind.
    """

    run_id: int
    seed: int
    robot: int | None
    actuator: int | None
    magnitude: float
    onset: float
    kind: str | None

    @property
    def faulty(self) -> bool:
        """Whether this run has a fault."""
        return self.robot is not None

    def as_row(self) -> dict[str, Any]:
        """Return the spec as a flat dict (NaN onset becomes None)."""
        d = asdict(self)
        if isinstance(d["onset"], float) and math.isnan(d["onset"]):
            d["onset"] = None
        return d


def sample_runs(
    n_runs: int,
    *,
    n_robots: int,
    n_actuators: int,
    duration: float,
    sampling: FaultSampling | None = None,
    seed: int = 0,
) -> list[RunSpec]:
    """Draw the runs of a campaign.

    Parameters
    ----------
    n_runs : int
        Number of runs (>= 1).
    n_robots, n_actuators : int
        Team size and actuators per robot.
    duration : float
        Duration of a run (s); onsets are drawn as fractions of it.
    sampling : FaultSampling, optional
        Fault distribution; default :class:`FaultSampling()`.
    seed : int
        Campaign seed; run ``i`` uses ``SeedSequence([seed, i])``.

    Returns
    -------
    list of RunSpec

    Raises
    ------
    ArgumentError
        If a count is not a positive integer, the duration is not a positive number, the
        seed is not an integer >= 0, ``sampling`` is not a :class:`FaultSampling`, or it
        names a robot or actuator that does not exist.
    """
    for name, count in (("n_runs", n_runs), ("n_robots", n_robots),
                        ("n_actuators", n_actuators)):
        check_int(count, name, low=1)
    check_number(duration, "duration", low=0.0, low_open=True)
    check_seed(seed)
    if sampling is not None and not isinstance(sampling, FaultSampling):
        raise ArgumentError(f"sampling: expected a FaultSampling, received "
                            f"{type(sampling).__name__}")
    s = sampling or FaultSampling()
    robots = s.robots if s.robots is not None else tuple(range(n_robots))
    actuators = s.actuators if s.actuators is not None else tuple(range(n_actuators))
    if not robots or any(not 0 <= r < n_robots for r in robots):
        raise ArgumentError(
            f"sampling.robots: expected indices in 0..{n_robots - 1}, received {robots}"
        )
    if not actuators or any(not 0 <= a < n_actuators for a in actuators):
        raise ArgumentError(
            f"sampling.actuators: expected indices in 0..{n_actuators - 1}, received {actuators}"
        )
    specs = []
    for i in range(n_runs):
        ss = np.random.SeedSequence([seed, i])
        rng = np.random.default_rng(ss)
        run_seed = int(ss.generate_state(1, dtype=np.uint32)[0])
        # Draw every variate whatever the branch so the stream layout is fixed.
        u_free, u_rob, u_act, u_mag, u_sign, u_on, u_kind = rng.random(7)
        if u_free < s.fault_free_share:
            specs.append(RunSpec(i, run_seed, None, None, 0.0, math.nan, None))
            continue
        mag = s.magnitude[0] + u_mag * (s.magnitude[1] - s.magnitude[0])
        onset = duration * (
            s.onset_fraction[0] + u_on * (s.onset_fraction[1] - s.onset_fraction[0])
        )
        specs.append(
            RunSpec(
                run_id=i,
                seed=run_seed,
                robot=int(robots[int(u_rob * len(robots))]),
                actuator=int(actuators[int(u_act * len(actuators))]),
                magnitude=float(mag if u_sign < 0.5 else -mag),
                onset=float(onset),
                kind=s.kinds[int(u_kind * len(s.kinds))],
            )
        )
    return specs
