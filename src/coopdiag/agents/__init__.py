"""Per-robot online agents: decentralized localization and diagnosis (issue 11).

Pure computation (no transport, no files): :class:`RobotAgent` is one robot's agent,
:func:`run_agents` a deterministic in-process team over a recorded log. The live transport
is ``coopdiag.live``. See ``docs/live.md``, section "The agent".
"""

from coopdiag.agents.agent import RobotAgent
from coopdiag.agents.driver import AgentRunResult, run_agents
from coopdiag.agents.types import AgentOptions, AgentOutput, AgentStatus, SharedEstimate

__all__ = [
    "AgentOptions",
    "AgentOutput",
    "AgentRunResult",
    "AgentStatus",
    "RobotAgent",
    "SharedEstimate",
    "run_agents",
]
