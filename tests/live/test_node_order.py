"""Regressions of the live path against ``run_agents`` (the loss/delay degradation).

Two causes, found by replaying an agent process's exact received sequence offline
(``COOPDIAG_AGENT_TRACE``, docs/live.md "Ordering and bursts"):

* zenoh-python ran each subscriber's callback in its own Python thread: samples of
  different keys arrived reordered (IMU and ranges after later odometry), and the agent
  dropped them as late (295 of 5650 of r0's samples in a 50 s run);
* the first grid sample compiled the observer (15.8 s under load, after "ready"): the 5535
  samples queued meanwhile were handled as one batch and stepped once, so the agent
  shared no estimate for 15 s and its neighbours ranged to nobody.

The burst and warm-up tests are deterministic (no Zenoh traffic: a fake session); the
ordering test uses a router on loopback.
"""

from __future__ import annotations

import copy
import json
import threading
from typing import Any

import numpy as np

from coopdiag.live import wire
from coopdiag.live.agent_proc import AgentNode
from coopdiag.live.replay import replay_schedule

from ..agents.conftest import paper_log


class _Fifo:
    def __init__(self) -> None:
        self.waiting: list[bytes] = []

    def drain(self, out: list[tuple[str, bytes]], key: str | None = None) -> int:
        out.extend((key or "", p) for p in self.waiting)
        n, self.waiting = len(self.waiting), []
        return n


class FakeSession:
    def __init__(self) -> None:
        self.out: list[tuple[str, bytes]] = []
        self.fifos: dict[str, _Fifo] = {}

    def subscribe(self, key: str, cb: Any, msgtype: str | None = None) -> None:
        pass

    def subscribe_fifo(self, key: str, **kw: Any) -> _Fifo:
        return self.fifos.setdefault(key, _Fifo())

    def put(self, key: str, payload: bytes, msgtype: str | None = None) -> None:
        self.out.append((key, payload))


def _own_samples(robot: int, until: float) -> tuple[Any, list[tuple[str, bytes]]]:
    log, team = paper_log(14.0, None)  # test_restart's log (cached)
    sch = replay_schedule(log, team)
    rows = np.flatnonzero((sch.robot == robot) & (sch.t <= until))
    return team, [(sch.keys[sch.key_index[k]], sch.payloads[k]) for k in rows.tolist()]


def _feed(node: AgentNode, batches: list[list[tuple[str, bytes]]]) -> None:
    for b in batches:
        node.process(b)


def _published(s: FakeSession) -> list[float]:
    return [wire.decode_estimate(p, "r0").t for k, p in s.out if k == "r0/coopdiag/estimate"]


def test_a_burst_is_diagnosed_and_shared_at_the_times_it_covers() -> None:
    team, own = _own_samples(0, 3.0)
    burst, steady = FakeSession(), FakeSession()
    first = AgentNode(team, "r0", burst)
    second = AgentNode(team, "r0", steady, agent=copy.deepcopy(first.agent))  # one design
    _feed(first, [own])  # 3 s of samples in one batch (a stall)
    _feed(second, [[m] for m in own])  # one sample at a time
    t_burst, t_steady = _published(burst), _published(steady)
    assert len(t_burst) >= 29  # one per 0.1 s publish period, not one at the end
    assert np.max(np.diff(t_burst)) <= 0.1 + 1e-9
    np.testing.assert_allclose(t_burst, t_steady[:len(t_burst)])


def test_warm_up_leaves_the_agent_untouched_and_publishes_nothing() -> None:
    team, own = _own_samples(0, 1.0)
    s = FakeSession()
    node = AgentNode(team, "r0", s)
    _feed(node, [own[: len(own) // 2]])
    before = json.dumps(node.agent.snapshot())
    now, n = node.now, len(s.out)
    key, payload = own[-1]
    s.fifos[key].waiting.append(payload)  # a real sample waiting: not the warm-up's
    node.warm_up()
    assert json.dumps(node.agent.snapshot()) == before
    assert node.now == now and len(s.out) == n
    assert s.fifos[key].waiting == [payload]
    assert node.process() == 1 and node.now > now  # the next process() handles it


def test_samples_of_different_keys_arrive_in_link_order(router_and_client) -> None:  # type: ignore[no-untyped-def]
    """A callback still running holds back the next sample, whatever its key (with one
    Python thread per subscriber, the second key's sample overtook the first)."""
    router, client, _ = router_and_client
    order: list[str] = []
    b_seen, done, ready = threading.Event(), threading.Event(), threading.Event()

    def on_a(key: str, payload: bytes) -> None:
        if payload == b"probe":
            ready.set()
            return
        b_seen.wait(0.3)  # with the old handlers b is delivered meanwhile
        order.append("a")

    def on_b(key: str, payload: bytes) -> None:
        if payload == b"probe":
            return
        order.append("b")
        b_seen.set()
        done.set()

    client.subscribe("r0/a", on_a)
    client.subscribe("r0/b", on_b)
    from .conftest import deliver

    assert deliver(lambda: router.put("r0/a", b"probe"), ready)
    router.put("r0/b", b"probe")
    router.put("r0/a", b"x")
    router.put("r0/b", b"x")
    assert done.wait(10.0)
    assert order == ["a", "b"]
