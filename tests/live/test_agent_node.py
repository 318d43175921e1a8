"""AgentNode's wiring over Zenoh: its streams and neighbours in, its outputs out.

The agent here is a recording stub (the math is coopdiag.agents' and tested there): the
test checks that each key reaches the right handler with the decoded values, that the
clock follows the robot's stamps, and that outputs are published and decode back.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from coopdiag.live import wire
from coopdiag.live.agent_proc import AgentNode
from coopdiag.live.transport import NetworkFaults
from coopdiag.logs.team import TeamConfig

from .conftest import deliver

TEAM = TeamConfig.model_validate({
    "robots": [{"name": "r0", "id": 1, "model": "omni3",
                "topics": {"odom": "/r0/odom", "cmd": "/r0/cmd", "imu": "/r0/imu",
                           "ranges": "/r0/uwb"}},
               {"name": "r1", "id": 2, "model": "omni3"}],
    "beacons": [{"id": 101, "x": 0.0, "y": 0.0}],
})


@dataclass
class Out:
    estimate: Any
    status: Any


@dataclass
class Stub:
    neighbours: tuple[str, ...] = ("r1",)
    calls: list[tuple[Any, ...]] = field(default_factory=list)

    def on_odometry(self, t: float, pose: Any, twist: Any) -> None:
        self.calls.append(("odom", t, tuple(pose), tuple(twist)))

    def on_command(self, t: float, u: Any) -> None:
        self.calls.append(("cmd", t, tuple(u)))

    def on_imu(self, t: float, g: float, ax: float, ay: float) -> None:
        self.calls.append(("imu", t, g, ax, ay))

    def on_range(self, t: float, other: str, d: float, var: float) -> None:
        self.calls.append(("range", t, other, d, var))

    def on_neighbour(self, e: Any) -> None:
        self.calls.append(("nb", e.robot, e.seq, e.trusted))

    def plausible_time(self, t: float) -> bool:
        return t < 1e3  # a stamp beyond is refused as the clock (RobotAgent's max_jump_s)

    def step(self, now: float) -> Out | None:
        est = wire.Estimate("r0", now, len(self.calls), np.array([1.0, 2.0, 0.5]),
                            np.eye(3) * 0.01, True)
        st = wire.Diagnosis("r0", now, "OK", "ok", est.pose, 0.1, np.zeros(3),
                            np.zeros(3, dtype=bool), (), ("r1",), (), ())
        return Out(est, st)

    def snapshot(self) -> dict[str, Any]:
        return {"calls": len(self.calls)}


def test_agent_node_wiring(router_and_client, tmp_path) -> None:  # type: ignore[no-untyped-def]
    router, client, more = router_and_client
    stub = Stub()
    node = AgentNode(TEAM, "r0", client, agent=stub, state_path=tmp_path / "r0.json",
                     faults=NetworkFaults())
    diag: list[wire.Diagnosis] = []
    got = threading.Event()

    def on_diag(key: str, payload: bytes) -> None:
        diag.extend(wire.decode_diagnostics(payload))
        got.set()

    watcher = more()
    watcher.subscribe(wire.DIAGNOSTICS_KEY, on_diag)
    arrived = threading.Event()
    client.subscribe("r0/odom", lambda k, p: arrived.set())
    odom = wire.encode_odometry("r0", 1.0, np.array([1.0, 2.0, 0.1]), np.array([0.1, 0, 0]))
    assert deliver(lambda: router.put("r0/odom", odom), arrived)
    router.put("r0/cmd", wire.encode_command("r0", 1.01, np.array([1.0, 2.0, 3.0]), "effort")[0])
    router.put("r0/imu", wire.encode_imu("r0", 1.02, 0.3, 0.1, 0.2))
    router.put("r0/uwb", wire.encode_range("r0", 1.03, "1", "101", 4.5, 0.0025))
    router.put("r0/uwb", wire.encode_range("r0", 1.03, "1", "2", 3.5, 0.0))  # no variance
    router.put("r1/coopdiag/estimate", wire.encode_estimate(
        wire.Estimate("r1", 1.0, 7, np.zeros(3), np.eye(3), True)))
    # a stamp the agent finds implausible is handed to it but never becomes the clock
    router.put("r0/odom", wire.encode_odometry("r0", 5000.0, np.zeros(3), np.zeros(3)))
    deadline = time.monotonic() + 10
    while (len([c for c in stub.calls if c[0] != "odom"]) < 5 or
           not any(c[0] == "odom" and c[1] == 5000.0 for c in stub.calls)) and \
            time.monotonic() < deadline:
        node.inbox.wait(0.05)
        node.process()
    kinds = [c[0] for c in stub.calls]
    assert {"odom", "cmd", "imu", "range", "nb"} <= set(kinds)
    assert ("cmd", pytest.approx(1.01), (1.0, 2.0, 3.0)) in stub.calls
    assert ("range", pytest.approx(1.03), "101", 4.5, 0.0025) in stub.calls
    assert ("range", pytest.approx(1.03), "r1", 3.5, pytest.approx(TEAM.ranging.sigma ** 2)) \
        in stub.calls
    assert ("nb", "r1", 7, True) in stub.calls
    assert node.now == pytest.approx(1.03)
    assert got.wait(5.0)
    assert diag[-1].robot == "r0" and diag[-1].neighbours_used == ("r1",)
    node.save()
    assert (tmp_path / "r0.json").read_text() .startswith('{"calls"')
