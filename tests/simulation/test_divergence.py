"""Unicycle teams from the documented keys track; a diverging run is flagged (S11)."""

from pathlib import Path

import numpy as np
import pytest

from coopdiag.simulation import Scenario, simulate
from coopdiag.simulation.divergence import FAR_SCALES, tracking_divergence

PAPER = Path(__file__).resolve().parents[2] / "scenarios" / "paper.toml"


def _unicycle_team(**overrides: object) -> Scenario:
    base = Scenario.from_toml(PAPER)
    data = base.model_dump(mode="python")
    for rc in data["robots"]:
        rc["model"] = "unicycle"
    data["faults"] = []
    return Scenario.from_dict(data).with_overrides({"simulation.duration": 20.0, **overrides})


def test_heading_default_depends_on_the_model():
    omni = Scenario.from_toml(PAPER)
    assert omni.control.heading is None and omni.heading_law() == "reference"
    assert _unicycle_team().heading_law() == "path"
    assert _unicycle_team(**{"control.heading": "reference"}).heading_law() == "reference"


@pytest.mark.parametrize("seed", [0, 1])
def test_unicycle_team_from_documented_keys_tracks(seed):
    # 60 s: the old path law (world-frame x/y PID) ran away by ~30 m between 48 and 56 s.
    # Bound 1 m: the steady lateral offset of the path law is lookahead x crab angle
    # (1 m x ~0.05 rad for the 0.026 m/s slip at 0.5 m/s) plus the position fixes' noise;
    # measured 0.56 m max over 60 s for seeds 0-3 and 0.58 m over 300 s (seed 0),
    # docs/paper-notes.md, S20. It stays below the divergence flag's 2 x 4 m scale.
    r = simulate(_unicycle_team(**{"simulation.duration": 60.0,
                                   "simulation.store_every": 10}), seed=seed)
    err = np.linalg.norm(r.state[..., :2] - r.reference[..., :2], axis=2)
    after = r.time >= r.scenario.diagnosis.startup
    assert float(err[after].max()) < 1.0
    assert not any("tracking diverged" in n for n in r.notes)


def test_diverging_unicycle_team_is_flagged():
    r = simulate(_unicycle_team(**{"control.heading": "reference"}))
    err = np.linalg.norm(r.state[..., :2] - r.reference[..., :2], axis=2)
    assert float(err.max()) > 20.0  # the heading law that does not work drifts by tens of m
    flagged = [n for n in r.metrics()["warnings"] if "tracking diverged" in n]
    assert flagged and "robot 0" in " ".join(flagged)


def _series(err_of_t, T=400, radius=4.0):
    t = np.linspace(0.0, 40.0, T)
    ref = np.zeros((T, 1, 6))
    ref[:, 0, 0] = radius * np.cos(0.1 * t)
    ref[:, 0, 1] = radius * np.sin(0.1 * t)
    state = ref.copy()
    state[:, 0, 0] += err_of_t(t)
    return t, state, ref


@pytest.mark.parametrize(
    ("err", "flagged"),
    [
        (lambda t: 0.3 * np.sin(t), False),                 # bounded, small
        (lambda t: 0.5 * t, True),                          # growing past the 4 m scale
        (lambda t: 0.15 * t, False),                        # growing, within 2 scales (6 m)
        (lambda t: np.where(t < 20, 30.0, 0.1), True),      # far off (> FAR_SCALES scales)
        (lambda t: 3.0 * np.sin(0.5 * t) ** 2, False),      # oscillating within the scale
    ],
)
def test_divergence_definition(err, flagged):
    t, state, ref = _series(err)
    assert FAR_SCALES * 4.0 < 30.0  # the far-off case is beyond FAR_SCALES scales of 4 m
    assert bool(tracking_divergence(t, state, ref, startup=5.0)) is flagged


@pytest.mark.parametrize(("overrides", "t_div", "says", "not_says"), [
    ({"control.heading": "reference"}, 10.0, "set control.heading = 'path'", "already"),
    ({"faults": [{"robot": 0, "actuator": 0, "magnitude": 5.0, "start": 5.0}]}, 6.0,
     "already 'path'; the likely cause is its fault on actuator 0 (abrupt, 5, from 5 s",
     "set control.heading"),
    ({"faults": [{"robot": 0, "actuator": 0, "magnitude": 5.0, "start": 5.0}]}, 6.0,
     "set control.fault_tolerant = true, or use a smaller fault", "compensates here"),
    ({"faults": [{"robot": 0, "actuator": 0, "magnitude": 5.0, "start": 5.0}],
      "control.fault_tolerant": True}, 6.0, "larger than fault-tolerant control "
     "compensates here: use a smaller fault", "set control.fault_tolerant"),
    # a fault after the divergence, or on another robot, is not its cause
    ({"faults": [{"robot": 0, "actuator": 0, "magnitude": 5.0, "start": 9.0},
                 {"robot": 1, "actuator": 0, "magnitude": 5.0, "start": 1.0}]}, 6.0,
     "already 'path'; no fault of this robot had started", "fault_tolerant"),
])
def test_divergence_advice_follows_the_settings(overrides, t_div, says, not_says):
    from coopdiag.simulation.divergence import divergence_advice

    text = divergence_advice(_unicycle_team(**overrides), 0, t_div)
    assert says in text and not_says not in text, text


def test_divergence_note_gives_onset_scale_meaning_and_advice():
    t, state, ref = _series(lambda t: np.where(t < 20, 30.0, 0.1))
    seen = []

    def advice(robot: int, t_div: float) -> str:
        seen.append((robot, t_div))
        return "ADVICE"

    (note,) = tracking_divergence(t, state, ref, startup=5.0, advice=advice)
    assert seen == [(0, pytest.approx(5.0, abs=0.11))]  # first sample after start-up
    import re

    m = re.search(r"above ([0-9.]+) m from t = 5\.013 s \(more than 5 x the ([0-9.]+) m scale "
                  r"of its reference path: the radius of the disk holding that path", note)
    assert m and float(m[1]) == pytest.approx(5 * float(m[2]), rel=0.01), note
    assert note.endswith("; ADVICE")
    assert "control.heading" not in note  # no advice that ignores the settings


@pytest.mark.parametrize("seed", range(5))
def test_the_in_place_distance_is_numpys_norm_bit_for_bit(seed: int) -> None:
    from coopdiag.simulation.divergence import _norm2

    rng = np.random.default_rng(seed)
    a = rng.normal(size=(40, 9, 2)) * 10.0 ** rng.uniform(-6, 6, (40, 9, 1))
    b = rng.normal(size=(40, 9, 2))
    want = np.linalg.norm(a - b, axis=2)
    np.testing.assert_array_equal(_norm2(a[..., 0] - b[..., 0], a[..., 1] - b[..., 1]), want)
