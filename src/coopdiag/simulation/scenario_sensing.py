"""What a scenario's robots sense: ``[[beacons]]``, ``[sensors]``, ``[ranging]`` and
``[communication]``.

Rates are in Hz and must be whole multiples of the step (:mod:`coopdiag.simulation.scenario`).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, field_validator

from coopdiag.cooperation.ranging import RangingConfig
from coopdiag.cooperation.solvers import public_names
from coopdiag.models.registry import SCENARIO_OUTPUT_ALIASES, ScenarioOutputSet
from coopdiag.simulation.config_model import (
    XY,
    Finite,
    NonNeg,
    Pos,
    Prob,
    ScenarioTable,
    one_of,
)

__all__ = ["BeaconConfig", "CommunicationConfig", "RangingSection", "SensorConfig"]


class BeaconConfig(ScenarioTable):
    """``[[beacons]]``: a fixed anchor of known position (m)."""

    position: XY


class SensorConfig(ScenarioTable):
    """``[sensors]``: each robot's own sensors.

    The position outputs always come from cooperative localization; the output sets
    (:data:`coopdiag.models.registry.OUTPUT_SETS`) are ``"augmented"`` = the positions and the
    paper's ``[phi, xQ_dot, yQ_dot]`` (§6 of the paper) or ``"full"`` = those plus a gyro
    for ``phi_dot`` (docs/paper-notes.md U2: only the full set admits the UIO and FAFE).
    ``outputs = "paper"`` (the name before the output sets had one meaning) is read as
    ``"augmented"``.

    Parameters
    ----------
    outputs : {"full", "augmented"}
        :data:`~coopdiag.models.registry.ScenarioOutputSet`.
    rate : float
        Sampling rate (Hz) of the local sensors; the measurement is held between samples.
        ``1 / (rate dt)`` must be a whole number.
    phi_std, velocity_std, phidot_std : float
        Standard deviation of the white Gaussian noise on phi (rad), on each velocity
        (m/s) and on phi_dot (rad/s).
    """

    outputs: ScenarioOutputSet = "full"
    rate: Pos = 100.0
    phi_std: NonNeg = 0.0
    velocity_std: NonNeg = 0.0
    phidot_std: NonNeg = 0.0

    @field_validator("outputs", mode="before")
    @classmethod
    def _output_alias(cls, v: Any) -> Any:
        # "paper" named the 5-row set before the output sets had one meaning
        return SCENARIO_OUTPUT_ALIASES.get(v, v) if isinstance(v, str) else v


class RangingSection(ScenarioTable):
    """``[ranging]``: range measurements between robots and to beacons.

    The scenario-file section (rate, solver, schedule and the noise parameters); the
    measurement model it implies is :meth:`measurement_model`, a
    :class:`coopdiag.RangingConfig` (one name, one meaning: ``RangingConfig`` is the
    model :func:`coopdiag.measure_ranges` draws from, this class the file section).

    Parameters
    ----------
    rate : float
        Ranging / localization rate (Hz); ``1 / (rate dt)`` must be a whole number.
    sigma : float
        Standard deviation of the Gaussian range noise (m).
    bias : float
        Constant range bias (m).
    nlos_probability : float
        Probability that a measurement is a non-line-of-sight outlier.
    nlos_scale : float
        Mean of the exponential excess range of an outlier (m).
    dropout : float
        Probability that a measurement is missing.
    two_way : bool
        Measure ``d_ij`` and ``d_ji`` between robots and average them, as the paper does.
    two_way_anchors : bool
        Average beacon-robot ranges too (beacons that range actively); default: beacons
        are passive, one measurement per beacon-robot pair.
    method : {"gauss-newton", "levenberg-marquardt"}
        Solver of the range equations.
    solver : str
        Normal-equation solver of the engine's fixes: ``"auto"`` (default: the engine's
        choice, the iterative solver above ``EngineOptions.iterative_above`` robots, else
        :class:`~coopdiag.cooperation.localization.LocalizationProblem`'s ``"auto"``) or a
        public solver of the localization solver table (``"dense"``, ``"sparse"``,
        ``"iterative"`` or one registered since: :mod:`coopdiag.cooperation.solvers`).
    fix_gain : float
        How a new fix corrects the position output, in (0, 1]: the output is the
        dead-reckoned position (integrated measured velocities) ``p_dr`` and a fix ``p_fix``
        moves it to ``p_dr + fix_gain (p_fix - p_dr)`` (a complementary filter of fixes and
        odometry). 1 (default): the output jumps to each fix and is propagated with the
        measured velocity until the next one.
    scale : float
        Range scale error: a measured range is ``scale * d + bias + noise`` (a UWB clock or
        antenna-delay error; 1 = none). ``bias`` is the range offset.
    schedule : {"snapshot", "tdma"}
        How a *recorded* log (``coopdiag run --record``) ranges: ``"snapshot"``: every
        pair at each ranging instant (``rate``); ``"tdma"``: one pair per time slot of
        ``slot`` seconds, the pairs in turn, as real UWB devices do. The simulation's own
        localization always solves snapshots at ``rate``.
    slot : float
        TDMA slot length (s).
    """

    rate: Pos = 10.0
    sigma: NonNeg = 0.05
    bias: Finite = 0.0
    nlos_probability: Prob = 0.0
    nlos_scale: Pos = 0.5
    dropout: Prob = 0.0
    two_way: bool = True
    two_way_anchors: bool = False
    method: Literal["gauss-newton", "levenberg-marquardt"] = "gauss-newton"
    solver: str = "auto"
    fix_gain: Annotated[float, Field(gt=0.0, le=1.0)] = 1.0
    scale: Pos = 1.0
    schedule: Literal["snapshot", "tdma"] = "snapshot"
    slot: Pos = 0.01

    @field_validator("solver")
    @classmethod
    def _known_solver(cls, v: str) -> str:
        return one_of(v, ("auto", *public_names()),
                      "a solver of coopdiag.cooperation.solvers, or auto")

    def localization_solver(self, iterative: bool) -> str:
        """The ``solver=`` of the engine's ``LocalizationProblem``: :attr:`solver`, or with
        ``"auto"`` the engine's choice (``iterative``: the team is above
        ``EngineOptions.iterative_above`` robots)."""
        if self.solver != "auto":
            return self.solver
        return "iterative" if iterative else "auto"

    def measurement_model(
        self, loss: float = 0.0, *, two_way: bool | None = None
    ) -> RangingConfig:
        """The range measurement model of this section.

        Parameters
        ----------
        loss : float
            Probability that a range message is lost (``[communication] loss``): a range
            is missing if the measurement drops out *or* its message is lost.
        two_way : bool, optional
            Override of :attr:`two_way` (a recorded log stores one-way ranges).

        Returns
        -------
        coopdiag.RangingConfig
        """
        return RangingConfig(
            sigma=self.sigma,
            bias=self.bias,
            nlos_probability=self.nlos_probability,
            nlos_scale=self.nlos_scale,
            dropout=1.0 - (1.0 - self.dropout) * (1.0 - loss),
            two_way=self.two_way if two_way is None else two_way,
            two_way_anchors=self.two_way_anchors,
            scale=self.scale,
        )


class CommunicationConfig(ScenarioTable):
    """``[communication]``: who can range to whom, and message delivery.

    Parameters
    ----------
    range : float
        Communication (and ranging) range (m).
    latency : float
        Delay (s) between a ranging instant and the moment its position fix is available
        to the robot's observer (computation + communication); rounded to whole steps.
    loss : float
        Probability that a range message is lost (on top of ``ranging.dropout``).
    obstacles : list of polygons
        Each polygon a list of at least three (x, y) vertices; a pair of nodes without line
        of sight does not range.
    """

    range: Pos = 20.0
    latency: NonNeg = 0.0
    loss: Prob = 0.0
    obstacles: list[Annotated[list[XY], Field(min_length=3)]] = []  # noqa: RUF012 (pydantic)



