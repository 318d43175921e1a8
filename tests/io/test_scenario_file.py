"""TOML writing: round trips through the standard library's reader."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopdiag.io.scenario_file import dumps_toml, scenario_to_toml
from coopdiag.simulation.scenario import Scenario

keys = st.text(min_size=1, max_size=8)
scalars = (
    st.booleans()
    | st.integers(min_value=-(2**63), max_value=2**63 - 1)
    | st.floats(allow_nan=False)
    | st.text(max_size=12)
)
arrays = st.lists(scalars, max_size=4) | st.lists(st.lists(st.integers(), max_size=3), max_size=3)
leaf = scalars | arrays
tables = st.recursive(
    st.dictionaries(keys, leaf, max_size=4),
    lambda inner: st.dictionaries(keys, leaf | inner | st.lists(inner, min_size=1, max_size=3),
                                  max_size=4),
    max_leaves=12,
)


@settings(max_examples=50, deadline=None)
@given(tables)
def test_round_trip_through_tomllib(data: dict) -> None:
    assert tomllib.loads(dumps_toml(data)) == data


def test_special_values_strings_and_none() -> None:
    data = {
        "s": 'quote " back \\ tab \t nl \n del \x7f nul \x00 é 漢',
        "weird key": 1,
        "f": [math.inf, -math.inf, 1e-300, 0.1],
        "np": np.float64(2.5),
        "arr": np.arange(3),
        "none": None,
        "t": {"a": None, "b": (1, 2)},
    }
    back = tomllib.loads(dumps_toml(data))
    assert back["s"] == data["s"]
    assert back["weird key"] == 1
    assert back["f"] == [math.inf, -math.inf, 1e-300, 0.1]
    assert back["np"] == 2.5 and back["arr"] == [0, 1, 2]
    assert "none" not in back and back["t"] == {"b": [1, 2]}
    assert math.isnan(tomllib.loads(dumps_toml({"x": math.nan}))["x"])


def test_refuses_unknown_values() -> None:
    with pytest.raises(TypeError, match="cannot write"):
        dumps_toml({"x": object()})
    with pytest.raises(TypeError, match="keys must be strings"):
        dumps_toml({1: 2})  # type: ignore[dict-item]
    with pytest.raises(TypeError, match="expected a mapping"):
        dumps_toml([1])  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="expected a Scenario"):
        scenario_to_toml({"simulation": {}})


def test_paper_scenario_round_trip() -> None:
    s = Scenario.paper()
    text = scenario_to_toml(s)
    assert Scenario.from_dict(tomllib.loads(text)) == s
    variant = s.with_overrides({"control.fault_tolerant": True, "faults": []})
    assert Scenario.from_dict(tomllib.loads(scenario_to_toml(variant))) == variant
