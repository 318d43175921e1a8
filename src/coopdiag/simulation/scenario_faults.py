"""What acts on a scenario's robots unasked: ``[disturbance]`` and ``[[faults]]``.

Indices (robots, actuators, disturbance channels) are 0-based: the paper's f1 is
actuator 0; frequencies of sinusoids are in rad/s.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, field_validator, model_validator

from coopdiag.diagnosis.fault_kinds import fault_kind_names
from coopdiag.simulation.config_model import Finite, NonNeg, Pos, ScenarioTable, one_of

__all__ = ["DisturbanceConfig", "FaultConfig", "Sinusoid"]


class Sinusoid(ScenarioTable):
    """One term ``amplitude sin(frequency t + phase)`` of a disturbance channel.

    Parameters
    ----------
    channel : int
        Disturbance channel (0-based column of ``Dx``).
    amplitude : float
    frequency : float
        Angular frequency (rad/s).
    phase : float
        Phase (rad); ``cos w t`` is ``phase = pi/2``.
    """

    channel: Annotated[int, Field(ge=0)]
    amplitude: Finite = 1.0
    frequency: NonNeg = 1.0
    phase: Finite = 0.0


class DisturbanceConfig(ScenarioTable):
    """``[disturbance]``: the unknown input ``d(t)`` entering through ``Dx``.

    ``d(t) = amplitude * (sum of sinusoids + band-limited noise)``; the noise is white
    Gaussian noise through a first-order low-pass of cut-off ``noise_bandwidth`` (Hz),
    scaled to the stationary standard deviation ``noise_std``, independent per robot and
    channel.

    Parameters
    ----------
    amplitude : float
        Overall scale.
    sinusoids : list of Sinusoid
    noise_std : float
    noise_bandwidth : float
    """

    amplitude: NonNeg = 0.2
    sinusoids: list[Sinusoid] = []  # noqa: RUF012 (a pydantic field: copied per model)
    noise_std: NonNeg = 0.0
    noise_bandwidth: Pos = 1.0


class FaultConfig(ScenarioTable):
    """``[[faults]]``: an additive actuator fault ``f(t)`` on one robot (entering via ``F_x``).

    Parameters
    ----------
    robot : int
        0-based robot index.
    actuator : int
        0-based actuator (the paper's f1 is 0).
    kind : str
        A kind of the fault-kind registry (:mod:`coopdiag.diagnosis.fault_kinds`):
        ``abrupt``: a step of ``magnitude``; ``ramp`` (incipient): rises linearly to
        ``magnitude`` over ``ramp_time``; ``intermittent``: ``magnitude`` during the first
        ``duty * period`` of every ``period`` from ``start``; or one registered since.
    magnitude : float
        Size (N m of wheel torque).
    start : float
        Onset (s).
    end : float, optional
        End (s), default: the end of the run.
    ramp_time, period, duty : float
        Shape parameters (s, s, fraction).
    """

    robot: Annotated[int, Field(ge=0)] = 0
    actuator: Annotated[int, Field(ge=0)] = 0
    kind: str = "abrupt"
    magnitude: Finite = 5.0
    start: NonNeg = 40.0
    end: NonNeg | None = None
    ramp_time: Pos = 2.0
    period: Pos = 4.0
    duty: Annotated[float, Field(gt=0.0, le=1.0)] = 0.5

    @field_validator("kind")
    @classmethod
    def _known_kind(cls, v: str) -> str:
        return one_of(v, fault_kind_names(), "a fault kind of coopdiag.diagnosis.fault_kinds")

    @model_validator(mode="after")
    def _end_after_start(self) -> FaultConfig:
        if self.end is not None and self.end <= self.start:
            raise ValueError(
                f"end ({self.end}) must be after start ({self.start}); omit end for a "
                "fault lasting to the end of the run"
            )
        return self



