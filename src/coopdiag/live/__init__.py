"""Live, decentralized diagnosis over Zenoh (the ``[live]`` extra; docs/live.md).

* :mod:`coopdiag.live.wire`: CDR encode/decode of the ROS 2 messages, key layout;
* :mod:`coopdiag.live.transport`: Zenoh sessions on loopback, network-fault layer;
* :mod:`coopdiag.live.agent_proc`, :mod:`coopdiag.live.monitor`, :mod:`coopdiag.live.replay`,
  :mod:`coopdiag.live.orchestrate`: the ``agent``, ``monitor`` and ``live`` commands.

Nothing here is imported by ``import coopdiag``; only ``transport`` (and what uses it)
imports ``zenoh``.
"""
