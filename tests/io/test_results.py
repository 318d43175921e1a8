"""results.nc: layout (dims, attributes), exact round trip, groups, atomicity."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from coopdiag.errors import DimensionError
from coopdiag.io.results import read_results, result_groups, results_to_dataset, write_results
from coopdiag.simulation.scenario import Scenario

PAIRS = [
    ("true_state", "state"), ("state_estimate", "estimate"), ("reference_state", "reference"),
    ("measured_output", "output"), ("applied_input", "input"), ("injected_fault", "fault"),
    ("fault_estimate", "fault_estimate"), ("residual", "residual"), ("threshold", "threshold"),
    ("alarm", "alarm"), ("fix_position", "fix_position"), ("fix_true_position", "fix_true"),
    ("fix_converged", "fix_converged"), ("range_measured", "ranges"), ("range_pair", "pairs"),
    ("beacon_position", "beacons"),
]


def test_round_trip_values_dims_attributes(tmp_path: Path, synthetic_result) -> None:
    r = synthetic_result
    path = write_results(r, tmp_path / "results.nc")
    ds = read_results(path)
    assert dict(ds.sizes) == {"time": 30, "robot": 3, "state": 6, "output": 6, "input": 3,
                              "fault": 3, "fix": 6, "pair": 12, "beacon": 3, "xy": 2, "end": 2}
    assert ds["true_state"].dims == ("time", "robot", "state")
    assert ds["injected_fault"].dims == ("time", "robot", "fault")
    assert ds["range_measured"].dims == ("fix", "pair")
    for var, attr in PAIRS:
        np.testing.assert_array_equal(ds[var].values, np.asarray(getattr(r, attr)), err_msg=var)
    assert ds["alarm"].dtype == bool and ds["fix_converged"].dtype == bool
    assert np.isnan(ds["range_measured"].values[2, 4])
    np.testing.assert_array_equal(ds["time"].values, r.time)
    np.testing.assert_array_equal(ds["fix_time"].values, r.fix_time)
    assert list(ds["state"].values) == list(r.state_names)
    assert list(ds["input"].values) == list(r.input_names)
    assert list(ds["fault"].values) == ["f1", "f2", "f3"]
    assert ds.attrs["seed"] == 7
    assert ds.attrs["wall_time_s"] == 0.25
    assert Scenario.from_dict(tomllib.loads(ds.attrs["scenario_toml"])) == r.scenario
    assert ds["applied_input"].attrs["units"] == "N m"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.nc"]


def test_groups_hold_the_other_runs(tmp_path: Path, result_factory) -> None:
    runs = {"nominal": result_factory(seed=1), "faulty": result_factory(seed=2),
            "faulty_ftc": result_factory(seed=3)}
    path = write_results(runs, tmp_path / "results.nc", root="faulty")
    assert result_groups(path) == ["faulty_ftc", "nominal"]
    root = read_results(path)
    assert root.attrs["run"] == "faulty" and root.attrs["seed"] == 2
    for label, res in runs.items():
        ds = read_results(path, group=None if label == "faulty" else label)
        assert ds.attrs["run"] == label
        np.testing.assert_array_equal(ds["fault_estimate"].values, res.fault_estimate)
    # the file is closed after reading: it can be replaced at once
    write_results(runs["nominal"], path)
    assert result_groups(path) == []
    with pytest.raises(KeyError, match="not one of the runs"):
        write_results(runs, tmp_path / "x.nc", root="nope")


def test_inconsistent_shapes_are_refused(tmp_path: Path, synthetic_result) -> None:
    import dataclasses

    bad = dataclasses.replace(synthetic_result, residual=np.zeros((29, 3)))
    with pytest.raises(DimensionError, match="dimension 'time' has size 29"):
        results_to_dataset(bad)
    bad = dataclasses.replace(synthetic_result, state_names=("a", "b"))
    with pytest.raises(DimensionError, match="state_names: expected 6 names"):
        results_to_dataset(bad)
    with pytest.raises(DimensionError, match="without it"):
        results_to_dataset(object())
    assert list(tmp_path.iterdir()) == []


def test_failure_while_writing_leaves_old_file(tmp_path: Path, result_factory, monkeypatch):
    path = tmp_path / "results.nc"
    write_results(result_factory(seed=1), path)
    before = path.read_bytes()
    calls = {"n": 0}
    real = xr.Dataset.to_netcdf

    def failing(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:  # after the root group was written
            raise OSError("disk full (injected)")
        return real(self, *args, **kwargs)

    monkeypatch.setattr(xr.Dataset, "to_netcdf", failing)
    runs = {"faulty": result_factory(seed=2), "nominal": result_factory(seed=3)}
    with pytest.raises(OSError, match="injected"):
        write_results(runs, path)
    assert calls["n"] == 2
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.nc"]


def test_read_missing_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="no such results file"):
        read_results(tmp_path / "nope.nc")


def test_read_results_checks_the_manifest_of_its_output_set(tmp_path: Path,
                                                             result_factory) -> None:
    from coopdiag.errors import IntegrityError
    from coopdiag.io.atomic import publish

    publish(tmp_path / "a", lambda path: write_results(result_factory(seed=1), path("results.nc")),
            command=["coopdiag", "run", "a.toml"], version="0")
    assert read_results(tmp_path / "a" / "results.nc").attrs["seed"] == 1
    # a file changed after the set was published (e.g. another set's copied in): named
    nc = tmp_path / "a" / "results.nc"
    data = bytearray(nc.read_bytes())
    data[-1] ^= 0xFF
    nc.write_bytes(bytes(data))
    with pytest.raises(IntegrityError, match=r"a/results.nc: does not match its manifest.*"
                       r"`coopdiag run a.toml`"):
        read_results(nc)
    (tmp_path / "a" / "manifest.json").write_text('{"trunc')
    with pytest.raises(IntegrityError, match="damaged manifest"):
        read_results(tmp_path / "a" / "results.nc")


def _with_integrity(r):
    """The synthetic result with a fix status, per-actuator thresholds and alarms."""
    import dataclasses

    K, R = r.fix_converged.shape
    T, _, n_act = r.fault.shape
    status = np.zeros((K, R), dtype=np.int64)
    status[3, 1] = 4  # the NaN fix: unlocalizable
    status[1, 0], status[2, 2], status[5, 0] = 1, 2, 3
    fault_alarm = np.zeros((T, R, n_act), dtype=bool)
    fault_alarm[T // 2 + 3 :, 0, 0] = True  # the injected fault's actuator
    fault_alarm[4:7, 2, 1] = True  # a short false alarm on another robot and actuator
    return dataclasses.replace(r, fix_status=status, fault_alarm=fault_alarm,
                               fault_threshold=np.full((R, n_act), 0.3) + np.arange(n_act))


def test_fix_status_and_fault_alarm_round_trip(tmp_path: Path, synthetic_result) -> None:
    from coopdiag.cooperation.integrity import STATUS_NAMES

    r = _with_integrity(synthetic_result)
    ds = read_results(write_results(r, tmp_path / "results.nc"))
    st = ds["fix_status"]
    assert st.dims == ("fix", "robot") and st.dtype == np.int8
    np.testing.assert_array_equal(st.values, r.fix_status)
    # CF flags: a reader decodes the codes from the file alone
    meanings = st.attrs["flag_meanings"].split()
    assert meanings == ["ok", "not_converged", "inconsistent", "ambiguous", "unlocalizable"]
    assert meanings == list(STATUS_NAMES)
    np.testing.assert_array_equal(st.attrs["flag_values"], np.arange(5))
    assert len(st.attrs["flag_descriptions"].split("; ")) == 5
    decoded = dict(zip(st.attrs["flag_values"].tolist(), meanings, strict=True))
    assert decoded[int(st.values[3, 1])] == "unlocalizable"
    assert decoded[int(st.values[5, 0])] == "ambiguous"
    # which fixes were rejected, from the file: every non-ok code, and only those
    rejected = np.argwhere(st.values != 0).tolist()
    assert rejected == [[1, 0], [2, 2], [3, 1], [5, 0]]
    fa = ds["fault_alarm"]
    assert fa.dims == ("time", "robot", "fault") and fa.dtype == bool
    np.testing.assert_array_equal(fa.values, r.fault_alarm)
    # when each actuator's alarm was on
    on = ds["time"].values[fa.sel(robot=2, fault="f2").values]
    np.testing.assert_allclose(on, [0.4, 0.5, 0.6])
    # CF flags and the actuator convention in the file (0-based: f1 is actuator 0)
    np.testing.assert_array_equal(fa.attrs["flag_values"], [0, 1])
    assert fa.attrs["flag_meanings"].split() == ["no_alarm", "alarm"]
    assert fa.attrs["ancillary_variables"] == "fault_threshold"
    assert fa.attrs["persistence_s"] == r.scenario.diagnosis.fault_persistence
    assert "f1 is actuator 0" in fa.attrs["comment"]
    np.testing.assert_array_equal(ds["actuator"].values, np.arange(ds.sizes["fault"]))
    assert ds["actuator"].dims == ("fault",)
    np.testing.assert_array_equal(fa.isel(fault=1).values, fa.sel(fault="f2").values)
    # which alarm is which, and what fix_converged means
    assert ds["alarm"].attrs["long_name"].startswith("residual alarm")
    assert fa.attrs["long_name"].startswith("per-actuator fault alarm")
    assert "accepted" in ds["fix_converged"].attrs["long_name"]
    assert ds["fault_threshold"].dims == ("robot", "fault")
    np.testing.assert_array_equal(ds["fault_threshold"].values, r.fault_threshold)
    # a result without them (hand-built) still writes, without those variables
    plain = read_results(write_results(synthetic_result, tmp_path / "plain.nc"))
    assert not {"fix_status", "fault_alarm", "fault_threshold"} & set(plain.data_vars)


@pytest.mark.parametrize(
    ("field", "shape", "dim"),
    [("fix_status", (5, 3), "fix"), ("fault_alarm", (30, 3, 2), "fault"),
     ("fault_threshold", (2, 3), "robot")],
)
def test_integrity_fields_of_wrong_shape_are_refused(synthetic_result, field, shape, dim):
    import dataclasses

    bad = dataclasses.replace(_with_integrity(synthetic_result),
                              **{field: np.zeros(shape, dtype=np.int64)})
    with pytest.raises(DimensionError, match=rf"result.{field}: dimension '{dim}'"):
        results_to_dataset(bad)


def test_engine_run_carries_fix_status_and_fault_alarm(tmp_path: Path) -> None:
    from coopdiag.simulation import simulate

    s = Scenario.paper().with_overrides({"simulation.duration": 2.0, "faults.0.start": 1.0})
    r = simulate(s, seed=3)
    assert r.fix_status is not None and r.fault_alarm is not None
    ds = read_results(write_results(r, tmp_path / "results.nc"))
    np.testing.assert_array_equal(ds["fix_status"].values, r.fix_status)
    np.testing.assert_array_equal(ds["fault_alarm"].values, r.fault_alarm)
    # the file agrees with itself: a fix is accepted iff its status is ok
    np.testing.assert_array_equal(ds["fix_converged"].values, ds["fix_status"].values == 0)
