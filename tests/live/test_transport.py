"""Zenoh transport on loopback and the seeded receive-side fault layer."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from coopdiag.errors import ArgumentError
from coopdiag.live import wire
from coopdiag.live.transport import Inbox, NetworkFaults

from .conftest import deliver


def test_pub_sub_round_trip(router_and_client) -> None:  # type: ignore[no-untyped-def]
    _router, client, more = router_and_client
    other = more()
    got: list[tuple[str, bytes]] = []
    ev = threading.Event()

    def cb(key: str, payload: bytes) -> None:
        got.append((key, payload))
        ev.set()

    other.subscribe("r0/**", cb)
    payload = wire.encode_odometry("r0", 1.25, np.array([1.0, 2.0, 0.3]), np.zeros(3))
    assert deliver(lambda: client.put("r0/odom", payload), ev)  # client -> router -> client
    key, data = got[0]
    assert key == "r0/odom" and data == payload
    t, pose, _ = wire.decode_odometry(data)
    assert t == pytest.approx(1.25)
    np.testing.assert_allclose(pose, [1.0, 2.0, 0.3])


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_inbox_without_faults_keeps_order() -> None:
    clock = FakeClock()
    box = Inbox(clock=clock)
    for k in range(5):
        box.put("k", bytes([k]))
    assert [p for _, p in box.pop_due()] == [bytes([k]) for k in range(5)]


@pytest.mark.parametrize("loss", [0.0, 0.1, 0.3])
def test_inbox_loss_rate_and_seed(loss: float) -> None:
    n = 4000
    runs = []
    for _ in range(2):
        clock = FakeClock()
        box = Inbox(NetworkFaults(loss=loss, seed=5), clock=clock)
        for k in range(n):
            box.put("k", k.to_bytes(2, "little"))
        runs.append([p for _, p in box.pop_due()])
    assert runs[0] == runs[1]  # seeded
    assert abs(box.dropped / n - loss) < 4 * np.sqrt(loss * (1 - loss) / n) + 1e-12


def test_inbox_delay_and_reordering() -> None:
    clock = FakeClock()
    box = Inbox(NetworkFaults(delay_s=0.1, jitter_s=0.05, seed=1), clock=clock)
    for k in range(200):
        clock.t = 0.001 * k  # 1 kHz arrivals, jitter 50 ms: many overtake each other
        box.put("k", k.to_bytes(2, "little"))
    clock.t = 0.1 - 1e-9
    assert box.pop_due() == []  # nothing is due before the fixed delay
    clock.t = 0.199 + 0.1 + 0.05  # the last arrival plus the largest delay
    order = [int.from_bytes(p, "little") for _, p in box.pop_due()]
    assert sorted(order) == list(range(200))
    assert order != list(range(200))  # reordered
    assert len(box) == 0


def test_inbox_releases_at_due_time() -> None:
    clock = FakeClock()
    box = Inbox(NetworkFaults(delay_s=0.2), clock=clock)
    box.put("k", b"a")
    clock.t = 0.19
    assert box.pop_due() == []
    clock.t = 0.2
    assert box.pop_due() == [("k", b"a")]


@pytest.mark.parametrize("kw", [{"loss": 0.31}, {"delay_s": 0.25}, {"loss": float("nan")},
                                {"jitter_s": -0.01}])
def test_faults_out_of_range_are_refused(kw: dict[str, float]) -> None:
    with pytest.raises(ArgumentError, match="expected a number in"):
        NetworkFaults(**kw)
