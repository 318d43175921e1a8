"""The error messages of the configuration models: keys of a tagged union's member."""

import pytest

from coopdiag.errors import ScenarioError
from coopdiag.simulation.scenario import RobotConfig, Scenario
from coopdiag.simulation.scenario_robots import CircleReference, WaypointReference

WAYPOINTS = {"kind": "waypoints", "points": [[0, 0], [1, 1]], "q": 1}
CIRCLE = {"kind": "circle", "q": 1}


@pytest.mark.parametrize(
    ("build", "where", "member"),
    [
        (lambda: Scenario.from_dict({"robots": [{"reference": WAYPOINTS}]}),
         "robots.0.reference.q", WaypointReference),
        (lambda: Scenario.from_dict({"robots": [{"reference": CIRCLE}]}),
         "robots.0.reference.q", CircleReference),
        (lambda: RobotConfig(reference=WAYPOINTS), "reference.q", WaypointReference),
    ],
)
def test_an_unknown_key_lists_the_keys_of_the_tagged_member(build, where, member) -> None:
    # the tag ("waypoints") is not shown, and the allowed keys are that member's own
    with pytest.raises(ScenarioError) as exc:
        build()
    (line,) = [s.strip() for s in str(exc.value).splitlines()[1:]]
    assert line == (f"{where}: unknown key (value 1); allowed keys: "
                    + ", ".join(member.model_fields))
