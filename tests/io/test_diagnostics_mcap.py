"""diagnostics.mcap read back with mcap's reader and rosbags' CDR deserializer."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.typesys import Stores, get_typestore

from coopdiag.io.diagnostics_mcap import LEVELS, diagnostics_levels, write_diagnostics_mcap
from coopdiag.logs.pipeline import diagnose_log


def _synth() -> Any:
    name = "coopdiag_tests_logs_synth"
    if name not in sys.modules:
        path = Path(__file__).parents[1] / "logs" / "synth.py"
        spec = importlib.util.spec_from_file_location(name, path)
        assert spec is not None and spec.loader is not None
        sys.modules[name] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules[name])
    return sys.modules[name]


@pytest.fixture(scope="module")
def diag() -> Any:
    log, team, fusion = _synth().synthetic_log(duration=20.0, fault_at=13.0)
    return diagnose_log(log, team, fusion)


def test_roundtrip(diag: Any, tmp_path: Path) -> None:
    path = write_diagnostics_mcap(diag, tmp_path / "diagnostics.mcap", diagnostics_rate=5.0)
    assert [p.name for p in tmp_path.iterdir()] == ["diagnostics.mcap"]  # no temporary left
    ts = get_typestore(Stores.ROS2_HUMBLE)
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        topics = {c.topic: c for c in summary.channels.values()}
        schemas = summary.schemas
        d = topics["/diagnostics"]
        assert d.message_encoding == "cdr"
        assert schemas[d.schema_id].encoding == "ros2msg"
        assert schemas[d.schema_id].name == "diagnostic_msgs/msg/DiagnosticArray"
        for name in ("alpha", "beta"):
            for kind in ("pose", "residual", "fault_estimate"):
                c = topics[f"/coopdiag/{name}/{kind}"]
                assert c.message_encoding == "json"
                assert schemas[c.schema_id].encoding == "jsonschema"
        assert "/coopdiag/gamma/pose" in topics and "/coopdiag/gamma/residual" not in topics
        arrays, residual_msgs, poses = [], [], []
        for _, channel, message in reader.iter_messages():
            if channel.topic == "/diagnostics":
                msg = ts.deserialize_cdr(message.data, "diagnostic_msgs/msg/DiagnosticArray")
                stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                assert stamp == message.log_time == message.publish_time
                arrays.append((message.log_time, msg))
            elif channel.topic == "/coopdiag/beta/residual":
                residual_msgs.append((message.log_time, json.loads(message.data)))
            elif channel.topic == "/coopdiag/beta/pose":
                poses.append((message.log_time, json.loads(message.data)))
    # log time = sample time in ns on the log's clock (not shifted)
    t_ns = np.array([t for t, _ in residual_msgs])
    np.testing.assert_allclose(t_ns, np.round(diag.time * 1e9), atol=1.0)
    assert len(arrays) == pytest.approx(diag.time.size / 4, abs=1)  # 20 Hz grid -> 5 Hz
    # the statuses of one array: names, hardware ids, levels, values
    k_alarm = int(np.flatnonzero(diag.alarm[:, 1])[0])
    t_alarm = diag.time[k_alarm]
    after = [m for t, m in arrays if t >= t_alarm * 1e9 - 1]
    levels = diagnostics_levels(diag)
    for t, msg in arrays:
        k = int(np.argmin(np.abs(diag.time * 1e9 - t)))
        names = [s.name for s in msg.status]
        assert names == ["fdi/alpha/actuator0", "fdi/alpha/actuator1",
                         "fdi/beta/actuator0", "fdi/beta/actuator1", "fdi/beta/actuator2",
                         "fdi/gamma/actuator0", "fdi/gamma/actuator1", "fdi/gamma/actuator2"]
        assert [s.hardware_id for s in msg.status] == ["alpha"] * 2 + ["beta"] * 3 + ["gamma"] * 3
        flat = [int(levels[k, i, j]) for i, j in
                [(0, 0), (0, 1), (1, 0), (1, 1), (1, 2), (2, 0), (2, 1), (2, 2)]]
        assert [s.level for s in msg.status] == flat
        assert all(s.level == LEVELS["STALE"] for s in msg.status[5:])  # gamma: no commands
        beta0 = {kv.key: kv.value for kv in msg.status[2].values}
        assert set(beta0) >= {"residual", "threshold", "fault_estimate", "command", "unit"}
        if beta0["fault_estimate"] != "nan":
            assert float(beta0["fault_estimate"]) == pytest.approx(
                diag.fault_estimate[k, 1, 0], rel=1e-12)
        assert float(beta0["threshold"]) == pytest.approx(diag.threshold[1], rel=1e-12)
    # beta's vx deficit: an ERROR on actuator 0 at some array during the alarm
    assert any(m.status[2].level == LEVELS["ERROR"] for m in after)
    # nominal alpha: never an alarm level
    assert all(m.status[0].level in (LEVELS["OK"], LEVELS["STALE"]) for _, m in arrays)
    # poses: PoseInFrame fields, yaw as a quaternion
    t0, p0 = poses[len(poses) // 2]
    k = int(np.argmin(np.abs(diag.time * 1e9 - t0)))
    q = p0["pose"]["orientation"]
    assert 2 * np.arctan2(q["z"], q["w"]) == pytest.approx(
        np.angle(np.exp(1j * diag.heading[k, 1])), abs=1e-9)
    assert p0["pose"]["position"]["x"] == pytest.approx(diag.position[k, 1, 0])
    alarm_json = [m["alarm"] for _, m in residual_msgs]
    assert alarm_json == diag.alarm[:, 1].tolist()


def test_bad_rate(diag: Any, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="diagnostics_rate"):
        write_diagnostics_mcap(diag, tmp_path / "d.mcap", diagnostics_rate=0.0)
    assert not any(tmp_path.iterdir())
