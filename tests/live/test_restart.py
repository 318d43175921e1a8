"""An agent killed and restarted, live over Zenoh (in-process nodes, real agents).

Three agents run on their own client sessions; the replay publishes a short paper run at
2x real time. r2's agent is stopped at t = 2 s (team time; its last snapshot saved), its
neighbours must then report it stale (never used stale), and once it is restarted from
its snapshot they must use it again; the restarted agent continues its
sequence numbers (its state was restored, not started over).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

from coopdiag.live import wire
from coopdiag.live.agent_proc import AgentNode
from coopdiag.live.monitor import Monitor
from coopdiag.live.replay import publish, replay_schedule
from coopdiag.live.transport import Session

from ..agents.conftest import paper_log


class Running:
    def __init__(self, node: AgentNode) -> None:
        self.node, self.stop = node, threading.Event()
        self.thread = threading.Thread(target=node.run, args=(self.stop,), daemon=True)
        self.thread.start()

    def halt(self) -> None:
        self.stop.set()
        self.thread.join(10.0)
        assert not self.thread.is_alive()


def _wait(cond: Callable[[], bool], timeout: float) -> bool:
    ev = threading.Event()
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            return False
        ev.wait(0.05)
    return True


def test_kill_and_restart(router_and_client, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    router, watcher, client = router_and_client
    log, team = paper_log(14.0, None)
    schedule = replay_schedule(log, team)
    mon = Monitor(watcher, ["r0", "r1", "r2"], stale_after_s=0.5)
    state = {n: tmp_path / f"{n}.json" for n in ("r0", "r1", "r2")}
    sessions: list[Session] = []

    def start(name: str) -> Running:
        s = client()
        sessions.append(s)
        return Running(AgentNode(team, name, s, state_path=state[name]))

    agents = {n: start(n) for n in ("r0", "r1", "r2")}
    stop_pub = threading.Event()
    pub = threading.Thread(target=publish, args=(schedule, router),
                           kwargs={"speed": 2.0, "stop": stop_pub}, daemon=True)

    def r0_says(pred: Callable[[wire.Diagnosis], bool]) -> bool:
        return any(pred(d) for d in mon.diagnoses() if d.robot == "r0")

    def t_of(name: str) -> float:
        d = mon.last.get(name)
        return -1.0 if d is None else d[1].t

    restarted: Running | None = None
    try:
        pub.start()
        assert _wait(lambda: t_of("r2") >= 2.0, 60), "r2 never reached t = 2 s"
        agents["r2"].halt()
        seq_before = agents["r2"].node.agent.seq
        assert state["r2"].is_file()
        assert _wait(lambda: r0_says(lambda d: "r2" in d.neighbours_stale), 60), \
            "r0 never reported r2 stale while it was down"
        restarted = start("r2")
        assert restarted.node.restored
        t_back = t_of("r0")
        assert _wait(lambda: r0_says(lambda d: d.t > t_back and "r2" in d.neighbours_used),
                     90), "r0 did not take r2 back"
    finally:
        stop_pub.set()
        pub.join(10.0)
        for a in (*agents.values(), *([restarted] if restarted is not None else [])):
            a.halt()
    assert restarted.node.agent.seq > seq_before  # continued, not started over
    r0 = [d for d in mon.diagnoses() if d.robot == "r0"]
    stale_at = [d.t for d in r0 if "r2" in d.neighbours_stale]
    assert max(stale_at) > 2.0  # reported stale after it was stopped (it ran up to 2 s)
    # while r2 was reported stale it was not used
    assert not any("r2" in d.neighbours_used for d in r0 if "r2" in d.neighbours_stale)
    assert any(d.level == "WARN" for d in r0 if "r2" in d.neighbours_stale)
    assert len(r0) > 30
