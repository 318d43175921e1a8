"""Team files: load_team, every problem reported at once."""

from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import ValidationError

from coopdiag.errors import ScenarioError
from coopdiag.io.logs.bag_writer import team_to_toml
from coopdiag.io.team_file import load_team
from coopdiag.logs.team import RobotEntry, TeamConfig

GOOD = """
[[robots]]
name = "alpha"
model = "omni3"
id = 1
topics = { odom = "/alpha/odom", ranges = "/alpha/uwb" }

[[robots]]
name = "beta"
id = "B7"

[[beacons]]
id = 101
x = 0.0
y = 0

[ranging]
adapter = "nlink_parser/msg/LinktrackNodeframe2"
sigma = 0.2

[time]
source = "log"

[diagnosis]
startup = 2.0
"""


def test_good_file_and_round_trip(tmp_path: Path) -> None:
    p = tmp_path / "team.toml"
    p.write_text(GOOD)
    team = load_team(p)
    assert [r.name for r in team.robots] == ["alpha", "beta"]
    assert team.robots[1].id == "B7" and team.robots[1].model == "kinematic-omni"
    assert team.robots[0].topics.odom == "/alpha/odom" and team.robots[0].topics.cmd is None
    assert team.ranging.sigma == 0.2 and team.time.source == "log"
    assert team.diagnosis.startup == 2.0 and team.beacons[0].y == 0.0
    q = tmp_path / "again.toml"
    q.write_text(team_to_toml(team))
    assert load_team(q) == team


def test_every_problem_at_once(tmp_path: Path) -> None:
    p = tmp_path / "bad.toml"
    p.write_text("""
[[robots]]
name = "a"
model = "tank"
id = 3
topics = { odom = "/a/odom", lidar = "/a/scan" }

[[robots]]
name = "a"
id = "3"

[time]
source = "gps"
""")
    with pytest.raises(ScenarioError) as info:
        load_team(p)
    msg = str(info.value)
    assert "robots.0.model" in msg and '"tank"' in msg
    assert "robots.0.topics.lidar: unknown key" in msg
    assert "allowed keys: odom, cmd, imu, ranges, truth" in msg
    assert "time.source" in msg
    assert msg.startswith(f"{p}: 3 problems")
    p.write_text(GOOD.replace('id = "B7"', "id = 1").replace('name = "beta"', 'name = "alpha"'))
    with pytest.raises(ScenarioError, match=r"repeated: alpha.*unique over robots and beacons: 1"):
        load_team(p)


@pytest.mark.parametrize(("build", "line"), [
    (lambda: RobotEntry(name="a", id=1, model="tank"), r'model: "tank"'),
    (lambda: RobotEntry.model_validate({"name": "a", "id": 1, "x": 2}),
     r"x: unknown key \(value 2\); allowed keys: name, "),
    (lambda: TeamConfig(robots=[]), r"robots: \[\]"),
])
def test_team_models_raise_scenario_errors_not_pydantic_ones(build, line) -> None:
    with pytest.raises(ScenarioError, match=rf"^\w+: \d+ problems?\n  (.*\n  )*{line}") as err:
        build()
    assert not isinstance(err.value, ValidationError)


def test_unreadable_or_not_toml(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="cannot read the team file"):
        load_team(tmp_path / "nope.toml")
    p = tmp_path / "x.toml"
    p.write_text("[[robots]\nname=1")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_team(p)
    p.write_text("[ranging]\nsigma = 0.1\n")
    with pytest.raises(ScenarioError, match="robots: missing"):
        load_team(p)
