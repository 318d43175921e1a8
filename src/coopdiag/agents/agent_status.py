"""What a :class:`~coopdiag.agents.agent.RobotAgent` publishes: its shared estimate and its
status (docs/live.md, section "The agent": trust, levels and messages).

:func:`trust` says whether the estimate is shared as trusted (and why not),
:func:`neighbourhood` which neighbours are used or stale, :func:`agent_output` builds the
:class:`~coopdiag.agents.types.AgentOutput` of one publish.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from coopdiag.agents.types import AgentOutput, AgentStatus, Level, SharedEstimate

if TYPE_CHECKING:
    from coopdiag.agents.agent import RobotAgent

__all__ = ["agent_output", "neighbourhood", "trust"]


def neighbourhood(agent: RobotAgent, now: float) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The trusted neighbours in use and the stale ones at ``now``; a change is an event."""
    used, stale = [], []
    for n in agent.neighbours:
        est = agent.neighbour_estimates.get(n)
        if est is None:
            continue
        if now - est.t > agent.options.stale_after_s:
            stale.append(n)
            if n not in agent.stale:
                agent.events.append(f"neighbour {n} silent for {now - est.t:.3g} s (> "
                                   f"stale_after_s = {agent.options.stale_after_s:g}): "
                                   "dropped")
        else:
            if n in agent.stale:
                agent.events.append(f"neighbour {n} heard again: taken back")
            if est.trusted:
                used.append(n)
    agent.stale = set(stale)
    return tuple(used), tuple(stale)


def trust(agent: RobotAgent) -> tuple[bool, str]:
    """Whether the estimate is shared as trusted, and the reason when not (module docstring
    of :mod:`coopdiag.agents.agent`: initialized, sigma bound, NIS test, not relocalizing)."""
    o = agent.options
    if not agent.initialized:
        return False, "not localized (no odometry yet)"
    if agent.reloc.active:
        return False, f"relocalizing ({agent.reloc.reason})"
    if agent.position_sigma > o.max_trusted_sigma:
        return False, (f"position sigma {agent.position_sigma:.3g} m > max_trusted_sigma "
                       f"= {o.max_trusted_sigma:g} m")
    if len(agent.nis_recent) >= o.nis_window:
        m = float(np.mean(agent.nis_recent))
        if m > agent._nis_bound:
            return False, (f"range innovations inconsistent (mean NIS {m:.3g} over the "
                           f"last {o.nis_window} > {agent._nis_bound:.3g})")
    return True, ""


def agent_output(agent: RobotAgent, now: float) -> AgentOutput:
    used, stale = neighbourhood(agent, now)
    trusted, why = trust(agent)
    d = agent.diagnoser
    warnings = list(agent.events) + list(d.warnings)
    agent.events = []
    d.warnings = []
    problems = []
    if why:
        problems.append(why)
    if stale:
        problems.append(f"stale neighbours: {', '.join(stale)}")
    if agent.initialized and now - agent.t_last_fix > agent.options.fix_timeout_s:
        problems.append(f"no range fix for {now - agent.t_last_fix:.3g} s")
    if not d.valid and agent.reloc.active:
        problems.append("not diagnosed (own position being relocalized)")
    elif not d.valid:
        problems.append("not diagnosed (no fresh command or outputs)")
    elif not d.learned:
        problems.append("learning thresholds from the nominal start")
    elif not d.armed:
        problems.append("observer starting up")
    isolated = tuple(int(j) for j in np.flatnonzero(d.fault_alarm))
    level: Level
    if d.alarm or isolated:
        level = "ERROR"
        acts = ", ".join(str(j) for j in isolated) or "none isolated"
        message = f"fault alarm (actuators: {acts})"
        if problems:
            message += "; " + "; ".join(problems)
    elif problems:
        level, message = "WARN", "; ".join(problems)
    else:
        level, message = "OK", "nominal"
    agent.seq += 1
    vel = None
    mot = agent._motion(agent.t_filter) if agent.initialized else None
    if mot is not None:
        c, s = math.cos(float(agent.x[2])), math.sin(float(agent.x[2]))
        vel = np.array([c * mot[0] - s * mot[1], s * mot[0] + c * mot[1], mot[2]])
    t_est = agent.t_filter if agent.initialized else now
    est = SharedEstimate(agent.robot, float(t_est), agent.seq, agent.x.copy(),
                         agent.P.copy() if agent.initialized else np.eye(3) * 1e6,
                         trusted, vel)
    status = AgentStatus(agent.robot, float(now), level, message, d.f_hat.copy(),
                         d.fault_alarm.copy(), isolated, agent.position_sigma, used, stale,
                         tuple(warnings))
    return AgentOutput(est, status)
