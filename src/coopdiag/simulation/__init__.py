"""coopdiag.simulation: scenario, trajectories, controllers, profiles, the team engine."""

from coopdiag.simulation.result import SimulationResult
from coopdiag.simulation.scenario import Scenario

__all__ = ["Scenario", "SimulationResult"]
