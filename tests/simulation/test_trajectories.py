"""Reference trajectories: closed forms and finite-difference derivatives."""

import math

import numpy as np
import pytest

from coopdiag.simulation.scenario import CircleReference, WaypointReference
from coopdiag.simulation.trajectories import (
    TeamReferences,
    circle_reference,
    path_heading,
    reference_arrays,
    waypoint_reference,
)


def test_circle_values_and_derivatives():
    ref = CircleReference(center=(5.0, 3.5), radius=4.0, period=50.0, phase=0.3,
                          heading_offset=0.1)
    t = np.linspace(0, 50, 5001)
    x, a = circle_reference(ref, t)
    w = 2 * math.pi / 50
    np.testing.assert_allclose(np.hypot(x[:, 0] - 5, x[:, 1] - 3.5), 4.0)
    np.testing.assert_allclose(x[0, :3], [5 + 4 * math.cos(0.3), 3.5 + 4 * math.sin(0.3), 0.1])
    np.testing.assert_allclose(x[-1, :2], x[0, :2], atol=1e-12)  # one lap
    h = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(x[:, :3], h, axis=0)[1:-1], x[1:-1, 3:], atol=1e-5)
    np.testing.assert_allclose(np.gradient(x[:, 3:], h, axis=0)[1:-1], a[1:-1], atol=1e-5)
    assert np.hypot(*x[0, 3:5]) == pytest.approx(4 * w)  # 0.5 m/s


def test_waypoints_loop_and_stop():
    pts = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0)]
    loop = WaypointReference(points=pts, speed=0.5, loop=True, heading=0.7)
    t = np.array([0.0, 2.0, 5.0, 6.0, 10.47213595499958 + 1.0])
    x, a = waypoint_reference(loop, t)
    # lap length 2 + 1 + sqrt(5) = 5.236 m -> 10.472 s
    np.testing.assert_allclose(x[:4, :2], [[0, 0], [1, 0], [2, 0.5], [2, 1]], atol=1e-12)
    np.testing.assert_allclose(x[1, 3:5], [0.5, 0.0])
    np.testing.assert_allclose(x[4, :2], [0.5, 0.0], atol=1e-9)  # second lap
    assert np.all(x[:, 2] == 0.7) and np.all(a == 0)
    stop = WaypointReference(points=pts, speed=0.5, loop=False)
    xs, _ = waypoint_reference(stop, np.array([100.0]))
    np.testing.assert_allclose(xs[0, :2], [2.0, 1.0])
    np.testing.assert_allclose(xs[0, 3:], 0.0)


def test_reference_arrays_stack_robots():
    refs = [CircleReference(), WaypointReference(points=[(0, 0), (1, 0)])]
    x, a = reference_arrays(refs, np.arange(3.0))
    assert x.shape == (3, 2, 6) and a.shape == (3, 2, 3)


def test_path_heading_faces_along_the_circle():
    ref = CircleReference(center=(0.0, 0.0), radius=2.0, period=20.0, phase=1.0)
    t = np.linspace(0, 40, 4001)
    x, a = reference_arrays([ref], t, heading="path")
    w = 2 * np.pi / 20
    # tangent of a counter-clockwise circle: position angle + pi/2, continuous over 2 laps
    np.testing.assert_allclose(x[:, 0, 2], 1.0 + w * t + np.pi / 2, atol=1e-9)
    np.testing.assert_allclose(x[1:-1, 0, 5], w, rtol=1e-6)
    assert np.all(a[:, 0, 2] == 0)


@pytest.mark.parametrize("heading", ["reference", "path"])
@pytest.mark.parametrize("seed", [0, 1])
def test_team_references_bit_identical_to_per_robot(heading, seed):
    # the team's circles at once: the same bits as circle_reference robot by robot (the
    # engine's runs must not change when the references are vectorized)
    rng = np.random.default_rng(seed)
    refs = []
    for i in range(23):
        if i % 7 == 3:
            refs.append(WaypointReference(points=[(0.0, 0.0), (3.0, float(i)), (5.0, 1.0)],
                                          speed=0.4, loop=bool(i % 2)))
        else:
            refs.append(CircleReference(center=tuple(rng.uniform(-50, 50, 2)),
                                        radius=float(rng.uniform(0.5, 6.0)),
                                        period=float(rng.uniform(5.0, 80.0)),
                                        phase=float(rng.uniform(-7.0, 7.0)),
                                        heading_offset=float(rng.uniform(-3.0, 3.0))))
    t = np.arange(1234, 1234 + 173) * 0.01
    team = TeamReferences.of(refs, heading)
    x, a = team.at(t)
    assert x.shape == (t.size, len(refs), 6) and a.shape == (t.size, len(refs), 3)
    for i, ref in enumerate(refs):
        one = circle_reference if isinstance(ref, CircleReference) else waypoint_reference
        xi, ai = one(ref, t)
        if heading == "path":
            xi = path_heading(xi, t)
            ai[:, 2] = 0.0
        assert np.array_equal(x[:, i], xi) and np.array_equal(a[:, i], ai), i
    xr, ar = reference_arrays(refs, t, heading=heading)
    assert np.array_equal(xr, x) and np.array_equal(ar, a)


def test_team_references_only_circles_and_empty_times():
    refs = [CircleReference(phase=0.1 * i) for i in range(4)]
    x, a = TeamReferences.of(refs).at(np.array([]))
    assert x.shape == (0, 4, 6) and a.shape == (0, 4, 3)
    x, _ = TeamReferences.of(refs).at(np.array([0.0]))
    np.testing.assert_allclose(x[0, :, 0], 5.0 + 4.0 * np.cos(0.1 * np.arange(4)))
