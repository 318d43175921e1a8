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
