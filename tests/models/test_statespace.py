"""LinearModel: validation, ZOH discretization against scipy/python-control, interop."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.signal

import coopdiag as cd
from coopdiag.models.statespace import as_abc, as_ac


def _random_model(seed: int, n: int = 4, m: int = 2, p: int = 3) -> cd.LinearModel:
    rng = np.random.default_rng(seed)
    return cd.LinearModel(
        rng.normal(size=(n, n)),
        rng.normal(size=(n, m)),
        rng.normal(size=(p, n)),
        Dx=rng.normal(size=(n, 2)),
        Fx=rng.normal(size=(n, 1)),
    )


def test_sizes_and_readonly() -> None:
    mdl = _random_model(0)
    assert (mdl.n_states, mdl.n_inputs, mdl.n_outputs) == (4, 2, 3)
    assert (mdl.n_disturbances, mdl.n_faults) == (2, 1)
    assert not mdl.is_discrete
    with pytest.raises(ValueError, match="read-only"):
        mdl.A[0, 0] = 1.0
    with pytest.raises(AttributeError):
        mdl.A = np.eye(4)  # type: ignore[misc]


def test_inputs_are_copied() -> None:
    A = np.eye(2)
    mdl = cd.LinearModel(A, np.ones((2, 1)), np.ones((1, 2)))
    A[0, 0] = 5.0
    assert mdl.A[0, 0] == 1.0


@pytest.mark.parametrize(
    ("kwargs", "match", "error"),
    [
        ({"A": np.ones((2, 3))}, "square", cd.DimensionError),
        ({"B": np.ones((3, 1))}, "2 rows", cd.DimensionError),
        ({"C": np.ones((1, 3))}, "2 columns", cd.DimensionError),
        ({"Dx": np.ones((3, 1))}, "Dx: expected 2 rows", cd.DimensionError),
        ({"Fx": np.ones(2)}, "Fx: expected a 2-D", cd.DimensionError),
        ({"A": [[np.nan, 0], [0, 0]]}, "finite", cd.DimensionError),
        ({"dt": 0.0}, "positive", cd.ArgumentError),
        ({"dt": -1.0}, "positive", cd.ArgumentError),
        ({"dt": True}, "positive", cd.ArgumentError),
        ({"dt": "0.1"}, "positive", cd.ArgumentError),
    ],
)
def test_validation_errors(
    kwargs: dict[str, object], match: str, error: type[Exception]
) -> None:
    base: dict[str, object] = {"A": np.eye(2), "B": np.ones((2, 1)), "C": np.ones((1, 2))}
    base.update(kwargs)
    with pytest.raises(error, match=match):
        cd.LinearModel(**base)  # type: ignore[arg-type]


@pytest.mark.parametrize("dt", [0.01, 0.1, 1.0])
def test_zoh_matches_scipy_cont2discrete(dt: float) -> None:
    mdl = _random_model(1)
    G = np.hstack([mdl.B, mdl.Dx, mdl.Fx])  # type: ignore[list-item]
    Ad, Gd, Cd, _, _ = scipy.signal.cont2discrete(
        (mdl.A, G, mdl.C, np.zeros((3, G.shape[1]))), dt, method="zoh"
    )
    d = mdl.discretize(dt)
    assert d.dt == dt and d.is_discrete
    np.testing.assert_allclose(d.A, Ad, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(d.B, Gd[:, :2], rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(d.Dx, Gd[:, 2:4], rtol=1e-12, atol=1e-13)  # type: ignore[arg-type]
    np.testing.assert_allclose(d.Fx, Gd[:, 4:], rtol=1e-12, atol=1e-13)  # type: ignore[arg-type]
    np.testing.assert_array_equal(d.C, Cd)


def test_zoh_matches_control_c2d_for_singular_A() -> None:
    robot = cd.Omni3()
    mdl = cd.LinearModel.from_robot(robot, phi=0.3, phidot=0.5)
    assert np.linalg.matrix_rank(mdl.A) < 6  # integrators: A is singular
    ref = control.c2d(mdl.to_control(), 0.05, method="zoh")
    d = mdl.discretize(0.05)
    np.testing.assert_allclose(d.A, ref.A, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(d.B, ref.B, rtol=1e-12, atol=1e-12)


def test_zoh_of_integrator_by_hand() -> None:
    # x'' = u: Ad = [[1, h], [0, 1]], Bd = [h^2/2, h]
    h = 0.3
    d = cd.LinearModel([[0, 1], [0, 0]], [[0], [1]], [[1, 0]]).discretize(h)
    np.testing.assert_allclose(d.A, [[1, h], [0, 1]], atol=1e-15)
    np.testing.assert_allclose(d.B, [[h**2 / 2], [h]], atol=1e-15)


def test_discretize_errors() -> None:
    mdl = _random_model(2)
    with pytest.raises(cd.ArgumentError, match="positive"):
        mdl.discretize(0.0)
    with pytest.raises(cd.DimensionError, match="continuous-time"):
        mdl.discretize(0.1).discretize(0.1)


def test_from_control_roundtrip() -> None:
    mdl = _random_model(3)
    sys = control.ss(mdl.A, mdl.B, mdl.C, 0)
    back = cd.LinearModel.from_control(sys, Dx=mdl.Dx)
    np.testing.assert_array_equal(back.A, mdl.A)
    np.testing.assert_array_equal(back.B, mdl.B)
    np.testing.assert_array_equal(back.C, mdl.C)
    np.testing.assert_array_equal(back.Dx, mdl.Dx)  # type: ignore[arg-type]
    assert back.dt is None
    disc = cd.LinearModel.from_control(control.ss(mdl.A, mdl.B, mdl.C, 0, 0.2))
    assert disc.dt == 0.2
    tc = mdl.to_control()
    np.testing.assert_array_equal(tc.A, mdl.A)
    assert tc.dt == 0


def test_from_control_errors() -> None:
    mdl = _random_model(4)
    with pytest.raises(cd.DimensionError, match="feedthrough"):
        cd.LinearModel.from_control(control.ss(mdl.A, mdl.B, mdl.C, np.ones((3, 2))))
    with pytest.raises(cd.DimensionError, match="unspecified"):
        cd.LinearModel.from_control(control.ss(mdl.A, mdl.B, mdl.C, 0, True))
    with pytest.raises(cd.DimensionError, match="StateSpace"):
        cd.LinearModel.from_control(np.eye(3))


def test_as_abc_accepts_matrices_systems_and_models() -> None:
    mdl = _random_model(5)
    sys = control.ss(mdl.A, mdl.B, mdl.C, 0)
    for obj in (sys, mdl):
        A, B, C = as_abc(obj)
        np.testing.assert_array_equal(A, mdl.A)
        np.testing.assert_array_equal(B, mdl.B)
        np.testing.assert_array_equal(C, mdl.C)
        A2, C2 = as_ac(obj)
        np.testing.assert_array_equal(A2, mdl.A)
        np.testing.assert_array_equal(C2, mdl.C)
    A, B, C = as_abc(mdl.A.tolist(), mdl.B, mdl.C)
    assert A.dtype == np.float64


def test_as_abc_errors() -> None:
    mdl = _random_model(6)
    with pytest.raises(cd.DimensionError, match="without B"):
        as_abc(mdl.A, None, mdl.C)
    with pytest.raises(cd.DimensionError, match="state-space object and explicit"):
        as_abc(mdl, mdl.B, mdl.C)
    with pytest.raises(cd.DimensionError, match="A only"):
        as_ac(mdl.A)
    with pytest.raises(cd.DimensionError, match="4 columns"):
        as_ac(mdl.A, np.ones((2, 3)))


def test_from_robot_operating_point() -> None:
    robot = cd.Omni3()
    mdl = cd.LinearModel.from_robot(robot, phi=1.1, phidot=-0.4, outputs="full")
    np.testing.assert_array_equal(mdl.A, robot.A(-0.4))
    np.testing.assert_array_equal(mdl.B, robot.B(1.1))
    np.testing.assert_array_equal(mdl.Fx, robot.B(1.1))  # type: ignore[arg-type]
    np.testing.assert_array_equal(mdl.Dx, robot.Dx)  # type: ignore[arg-type]
    np.testing.assert_array_equal(mdl.C, np.eye(6))
    assert cd.LinearModel.from_robot(robot).n_outputs == 3
    # every output set of the registry, with the registry's C (one meaning everywhere):
    # augmented = the positions + C_paper's states, by hand the first five states
    np.testing.assert_array_equal(
        cd.LinearModel.from_robot(robot, outputs="augmented").C, np.eye(6)[:5])
    lss = cd.LargeScaleSystem.from_team([robot, cd.Unicycle()], outputs="augmented")
    np.testing.assert_array_equal(lss.C, np.kron(np.eye(2), np.eye(6)[:5]))
    with pytest.raises(cd.ArgumentError, match=r'output set \("paper", "augmented" or "full"\)'):
        cd.LinearModel.from_robot(robot, outputs="gps")  # type: ignore[arg-type]
    with pytest.raises(cd.DimensionError, match="6 columns"):
        cd.LinearModel.from_robot(robot, outputs=np.ones((2, 5)))
