"""metrics.json: layout, strict JSON (NaN -> null), the demo's key provenance."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopdiag.io.metrics import (
    DEMO_KEY_SOURCE,
    demo_metrics,
    metrics_to_json,
    read_metrics,
    to_json_value,
    validate_metrics,
    write_metrics,
)

SPEC_KEYS = (
    "localization_rmse_m", "localization_max_error_m", "position_estimate_max_error_m",
    "tracking_error_max_m", "fault_detected", "fault_detection_delay_s", "isolated_actuator",
    "fault_estimate_settle_5pct_s", "nominal_fault_estimate_max", "false_alarms",
)


def _strict_loads(text: str) -> Any:
    def refuse(tok: str) -> None:
        raise AssertionError(f"non-standard JSON token {tok}")

    return json.loads(text, parse_constant=refuse)


def _run_metrics(base: float) -> dict[str, Any]:
    """Distinct values per run so the provenance of each key is visible."""
    m: dict[str, Any] = {k: base + i for i, k in enumerate(SPEC_KEYS)}
    m["fault_detected"] = base > 150
    m["isolated_actuator"] = int(base)
    m["per_robot"] = {k: [m[k], base - 1.0, math.nan] for k in SPEC_KEYS}
    return m


def test_nan_and_inf_become_null_and_numpy_becomes_plain() -> None:
    m = {
        "a": np.float64("nan"), "b": math.inf, "c": np.int64(3), "d": np.bool_(True),
        "e": None, "per_robot": {"a": np.array([1.0, np.nan]), "c": [np.int32(1), 2]},
    }
    text = metrics_to_json(m)
    data = _strict_loads(text)
    assert data == {"a": None, "b": None, "c": 3, "d": True, "e": None,
                    "per_robot": {"a": [1.0, None], "c": [1, 2]}}
    assert type(data["c"]) is int and type(data["d"]) is bool
    assert text.endswith("\n")


@settings(max_examples=50, deadline=None)
@given(st.dictionaries(st.text(min_size=1, max_size=6).filter(lambda k: k != "per_robot"),
                       st.floats() | st.integers() | st.booleans() | st.none(), max_size=8))
def test_any_scalar_metrics_give_strict_json(m: dict[str, Any]) -> None:
    data = _strict_loads(metrics_to_json(m))
    assert set(data) == set(m)
    for k, v in m.items():
        if isinstance(v, float) and not math.isfinite(v):
            assert data[k] is None
        else:
            assert data[k] == v


def test_layout_is_enforced() -> None:
    with pytest.raises(ValueError, match=r"metrics\['x'\]: expected a JSON scalar"):
        validate_metrics({"x": [1, 2]})
    with pytest.raises(ValueError, match="one length"):
        validate_metrics({"per_robot": {"a": [1, 2], "b": [1]}})
    with pytest.raises(ValueError, match="list of JSON scalars"):
        validate_metrics({"per_robot": {"a": 1}})
    with pytest.raises(ValueError, match="object of lists"):
        validate_metrics({"per_robot": [1]})
    with pytest.raises(ValueError, match=r"metrics\['nominal'\]"):
        validate_metrics({"nominal": 3})
    with pytest.raises(TypeError, match="no JSON representation"):
        validate_metrics({"x": object()})


def test_demo_provenance_follows_spec() -> None:
    nominal, faulty, ftc = _run_metrics(100.0), _run_metrics(200.0), _run_metrics(300.0)
    out = demo_metrics(nominal, faulty, ftc)
    runs = {"nominal": nominal, "faulty": faulty, "faulty_ftc": ftc}
    expected_source = {
        "false_alarms": "nominal", "nominal_fault_estimate_max": "nominal",
        "position_estimate_max_error_m": "nominal", "fault_detected": "faulty",
        "fault_detection_delay_s": "faulty", "isolated_actuator": "faulty",
        "fault_estimate_settle_5pct_s": "faulty", "tracking_error_max_m": "faulty_ftc",
    }
    for k, src in expected_source.items():
        assert DEMO_KEY_SOURCE[k] == src
        assert out[k] == runs[src][k], k
        assert out["per_robot"][k][:2] == runs[src]["per_robot"][k][:2]
        assert out["per_robot"][k][2] is None
    for k in SPEC_KEYS:
        assert k in out and k in out["per_robot"]
    for name, m in runs.items():
        assert out[name]["tracking_error_max_m"] == m["tracking_error_max_m"]
        assert out[name]["per_robot"]["false_alarms"][0] == m["false_alarms"]
    assert list(out)[-3:] == ["nominal", "faulty", "faulty_ftc"]
    _strict_loads(metrics_to_json(out))


def test_write_and_read_back(tmp_path: Path) -> None:
    m = _run_metrics(1.0)
    p = write_metrics(m, tmp_path / "metrics.json")
    back = read_metrics(p)
    assert back == to_json_value(m)
    with pytest.raises(ValueError, match=r"metrics\['bad'\]: expected a JSON scalar"):
        write_metrics({"bad": [1]}, tmp_path / "m2.json")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["metrics.json"]


def test_faults_and_warnings_lists() -> None:
    entry = {"robot": 0, "actuator": 1, "kind": "ramp", "start": 4.0, "detected": True,
             "detection_delay_s": 0.1, "isolated_actuators": [1], "isolated_correctly": True,
             "size_estimate": {"slope": 2.0, "final": math.nan}, "settle_5pct_s": None}
    runs = []
    for base, warns in ((100.0, []), (200.0, ["robot 0: lost fixes"]), (300.0, ["slow", "x"])):
        m = _run_metrics(base)
        m["faults"] = [entry] if base > 150 else []
        m["warnings"] = warns
        runs.append(m)
    one = _strict_loads(metrics_to_json(runs[1]))
    assert one["faults"][0]["size_estimate"] == {"slope": 2.0, "final": None}
    assert one["warnings"] == ["robot 0: lost fixes"]
    demo = demo_metrics(*runs)
    assert demo["faults"] == demo["faulty"]["faults"]
    assert demo["warnings"] == ["faulty: robot 0: lost fixes", "faulty_ftc: slow",
                                "faulty_ftc: x"]
    for bad, match in (({"warnings": "one string"}, "list of strings"),
                       ({"warnings": [1]}, "list of strings"),
                       ({"faults": [1.0]}, "list of objects")):
        with pytest.raises(ValueError, match=match):
            validate_metrics({**runs[0], **bad})
