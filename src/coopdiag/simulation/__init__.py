"""coopdiag.simulation: scenario, trajectories, controllers, profiles, the team engine."""

from coopdiag.simulation.config_errors import format_validation_error
from coopdiag.simulation.controllers import PIDGains, computed_torque, pid_gains
from coopdiag.simulation.engine import (
    EngineOptions,
    clear_design_cache,
    learning_rate,
    observer_design,
    output_matrix,
    simulate,
)
from coopdiag.simulation.profiles import disturbance_signal, fault_profile, fault_signal
from coopdiag.simulation.result import SimulationResult
from coopdiag.simulation.scenario import Scenario
from coopdiag.simulation.teams import team_layout, team_scenario
from coopdiag.simulation.trajectories import reference_arrays

__all__ = [
    "EngineOptions",
    "PIDGains",
    "Scenario",
    "SimulationResult",
    "clear_design_cache",
    "computed_torque",
    "disturbance_signal",
    "fault_profile",
    "fault_signal",
    "format_validation_error",
    "learning_rate",
    "observer_design",
    "output_matrix",
    "pid_gains",
    "reference_arrays",
    "simulate",
    "team_layout",
    "team_scenario",
]
