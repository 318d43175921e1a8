"""A :class:`~coopdiag.agents.agent.RobotAgent`'s health: clock jumps, restart gaps, lost
lock and relocalization (docs/live.md, section "The agent").

* :func:`plausible`: a message more than ``max_jump_s`` ahead of the clock is dropped
  until ``jump_confirm`` messages in a row agree with it;
* :func:`resume`: the first message after a restore inflates the covariance for the gap,
  and relocalizes when that leaves the agent too uncertain;
* :func:`rewind`: a clock far ahead of every stream restarts at the streams' time;
* :func:`lose_lock` and :func:`try_relocalize`: lost lock, and the relocalization from
  beacon ranges that ends it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from coopdiag.agents import pose_filter as pf
from coopdiag.agents.relocalize import inflate_for_gap, inflate_lost

if TYPE_CHECKING:
    from coopdiag.agents.agent import FloatArray, RobotAgent

__all__ = ["lose_lock", "plausible", "resume", "rewind", "try_relocalize"]


def plausible(agent: RobotAgent, t: float, what: str) -> bool:
    """False for a message more than ``max_jump_s`` ahead of the clock, until
    ``jump_confirm`` messages in a row agree with it (module docstring). ``step``'s
    ``now`` is the caller's clock and not checked (``coopdiag.live`` adopts only
    :meth:`plausible_time` stamps as its clock)."""
    o = agent.options
    if agent.plausible_time(t):
        agent.jump_run = 0
        return True
    if agent.jump_run > 0 and abs(t - agent.jump_t) <= o.max_jump_s:
        agent.jump_run += 1
    else:
        agent.jump_run = 1
    agent.jump_t = max(t, agent.jump_t) if agent.jump_run > 1 else t
    if agent.jump_run >= o.jump_confirm:
        agent.events.append(f"clock jumped {t - agent.t_filter:.3g} s ahead, confirmed by "
                           f"{agent.jump_run} messages in a row: adopted")
        agent.jump_run = 0
        return True
    agent.counts["implausible_stamp"] += 1
    if agent.jump_run == 1:
        agent.events.append(f"{what} stamped {t:.6g} s, {t - agent.t_filter:.3g} s ahead "
                           f"of the clock (> max_jump_s = {o.max_jump_s:g} s): dropped "
                           "as implausible")
    return False


def resume(agent: RobotAgent, t: float) -> None:
    """First message after a restore at ``t``: inflate for the gap, maybe relocalize."""
    gap = t - agent.t_filter
    if gap <= agent._input_timeout:
        return
    o = agent.options
    agent.P = inflate_for_gap(agent.P, gap, o.max_speed, o.max_yaw_rate)
    msg = (f"restored from a snapshot {gap:.3g} s old: position sigma inflated to "
           f"{agent.position_sigma:.3g} m, heading sigma to "
           f"{math.sqrt(max(float(agent.P[2, 2]), 0.0)):.3g} rad (max_speed = "
           f"{o.max_speed:g} m/s, max_yaw_rate = {o.max_yaw_rate:g} rad/s)")
    yaw_sigma = math.sqrt(max(float(agent.P[2, 2]), 0.0))
    if (agent.position_sigma > o.relocalize_sigma or yaw_sigma > o.relocalize_yaw_sigma) \
            and not agent.reloc.active:
        agent.reloc.start(t, f"restored from a snapshot {gap:.3g} s old", None)
        msg += "; relocalizing from beacon ranges, not diagnosed meanwhile"
    agent.events.append(msg)


def rewind(agent: RobotAgent, t: float) -> None:
    """The clock is far ahead of every stream (a poisoned stamp or snapshot): restart
    the clock at ``t`` and relocalize."""
    ahead = agent.t_filter - t
    agent.counts["clock_rewound"] += 1
    agent.behind_run = 0
    agent.t_filter = t
    agent.t_grid0, agent.k_next, agent.t_next_publish = t, 0, t
    agent.t_twist, agent.t_gyro = -math.inf, -math.inf
    agent.commands = [c for c in agent.commands if c[0] <= t]
    agent.t_last_fix = min(agent.t_last_fix, t)
    reason = f"clock was {ahead:.3g} s ahead of the streams: rewound"
    agent.reloc.start(t, reason, None)
    agent.events.append(reason + "; relocalizing, not diagnosed meanwhile")


def lose_lock(agent: RobotAgent, t: float, reason: str, anchor: FloatArray, z: float,
              R: float) -> None:
    """Lost lock at ``t`` (``reason``): inflate toward the range ``z`` to ``anchor``, relocalize."""
    agent.P = inflate_lost(agent.P, agent.x, anchor, z, R)
    agent.reloc.start(t, f"lost lock: {reason}", agent._motion(t))
    agent.rejected_run = 0
    agent.events.append(f"lost lock: {reason}; relocalizing from beacon ranges, not "
                       "diagnosed meanwhile")


def try_relocalize(agent: RobotAgent, t: float) -> None:
    """Solve the relocalization at ``t``; when it succeeds, restart from its pose."""
    res = agent.reloc.solve(t, agent._qv, agent._qw)
    if res is None:
        return
    agent.x = np.array(res.x[:3], dtype=np.float64)
    agent.x[2] = pf._wrap(float(agent.x[2]))
    P = np.array(res.P[:3, :3], dtype=np.float64)
    agent.P = 0.5 * (P + P.T)
    agent.yaw_unwrapped = float(agent.x[2])
    span = t - res.t_start
    agent.reloc.clear()
    agent.rejected_run = 0
    agent.nis_recent = []
    agent.t_last_fix = t
    agent.counts["relocalizations"] += 1
    agent.events.append(f"relocalized from {res.n_ranges} beacon ranges over {span:.3g} s "
                       f"(position sigma {agent.position_sigma:.3g} m); diagnosis restarts")
