"""Engine stage: team set-up — models, observer designs per model group, stacked matrices.

:func:`prepare` turns a scenario into a :class:`Setup`: everything fixed during a run,
with the matrices the kernel reads stacked once per robot *model* (a team of one model
shares one set) in the typed structures of :mod:`coopdiag.simulation._state`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from coopdiag.diagnosis.residuals import filter_gain
from coopdiag.errors import ScenarioError
from coopdiag.models.registry import team_problem
from coopdiag.models.robot import RobotModel
from coopdiag.simulation._design import learning_rate, model_key, observer_design, output_matrix
from coopdiag.simulation._state import ControlParams, ObserverMats, OutputMap, PlantMats, Timing
from coopdiag.simulation.controllers import PIDGains, pid_gains
from coopdiag.simulation.scenario import Scenario

if TYPE_CHECKING:  # the observers (cvxpy) are imported when a design is first made
    from coopdiag.observers.robot import RobotObserverDesign

__all__ = ["Group", "Setup", "prepare"]

FloatArray = NDArray[np.float64]


class Group(NamedTuple):
    """Robots of one model: the model, its observer design and the robots' indices."""

    model: RobotModel
    design: RobotObserverDesign
    members: NDArray[np.intp]


@dataclass(frozen=True)
class Setup:
    """Everything fixed during a run (sizes, rates, the kernel's structures, notes)."""

    R: int
    n: int
    p: int
    r: int
    q: int
    N: int
    dt: float
    ranging_every: int
    latency_steps: int
    models: tuple[RobotModel, ...]
    groups: tuple[Group, ...]
    gid: NDArray[np.int64]  #: group of each robot (R,)
    timing: Timing
    plant: PlantMats
    observer: ObserverMats
    outputs: OutputMap
    control: ControlParams
    gains: PIDGains
    noise_std: FloatArray  #: sensor noise standard deviation per output (p,)
    design_time: float
    notes: tuple[str, ...] = ()

    @property
    def store_every(self) -> int:
        """Steps between two stored samples."""
        return self.timing.store_every

    @property
    def sensor_every(self) -> int:
        """Steps between two sensor samples."""
        return self.timing.sensor_every

    @property
    def control_every(self) -> int:
        """Steps between two control updates."""
        return self.timing.control_every


def prepare(scn: Scenario) -> Setup:
    """Models, observer designs (cached), settle checks and stacked matrices of a team.

    Parameters
    ----------
    scn : Scenario

    Returns
    -------
    Setup

    Raises
    ------
    ScenarioError
        If the robots do not share their numbers of states, inputs and disturbances.
    UIOConditionError, InfeasibleLMIError, MissingMeasurementError, SolverError
        From the observer design.
    DimensionError
        If ``dt`` makes a discretized observer unstable.
    """
    import coopdiag.observers as obs

    dt = scn.simulation.dt
    models = [rc.make_model() for rc in scn.robots]
    # the scenario's validation asks the same rule (models.registry.team_problem)
    team = team_problem([(rc.model, int(m.n_states), int(m.n_inputs), int(m.Dx.shape[1]))
                         for rc, m in zip(scn.robots, models, strict=True)])
    if team is not None:
        raise ScenarioError(f"robots: {team}")
    n, r, q = int(models[0].n_states), int(models[0].n_inputs), int(models[0].Dx.shape[1])
    phi_i = int(models[0].phi_index)
    phidot_i = int(models[0].phidot_index)
    C = output_matrix(models[0], scn.sensors.outputs)
    p = C.shape[0]
    # observer designs (one per distinct model), cached within the process
    by_key: dict[tuple[str, str], list[int]] = {}
    for i, m in enumerate(models):
        by_key.setdefault(model_key(m), []).append(i)
    groups: list[Group] = []
    gid = np.zeros(len(models), dtype=np.int64)
    design_time = 0.0
    for g, idx in enumerate(by_key.values()):
        model = models[idx[0]]
        design, secs = observer_design(model, C, scn)
        design_time += secs
        groups.append(Group(model, design, np.asarray(idx, dtype=np.intp)))
        gid[idx] = g
    designs = [grp.design for grp in groups]
    gmodels = [grp.model for grp in groups]
    d0 = designs[int(gid[0])]
    psis = [learning_rate(design, scn) for design in designs]
    settle_notes: list[str] = []
    for grp, psi in zip(groups, psis, strict=True):
        obs.check_step_size(grp.design, dt, psi)
        msg = obs.settle_check(grp.design, psi, scn.observer.max_settle).warning(
            scn.simulation.duration)
        if msg is not None:
            settle_notes.append(msg if len(groups) == 1
                                else f"robots {grp.members.tolist()}: {msg}")

    # one set of matrices per group (a team of one model shares one set, kept in cache)
    def stack(get: Callable[[RobotObserverDesign], FloatArray]) -> FloatArray:
        return np.ascontiguousarray(np.stack([np.asarray(get(x), dtype=np.float64)
                                              for x in designs]))

    def stack_m(get: Callable[[RobotModel], FloatArray]) -> FloatArray:
        return np.ascontiguousarray(np.stack([np.asarray(get(x), dtype=np.float64)
                                              for x in gmodels]))

    out_state = np.argmax(C, axis=1).astype(np.int64)
    out_pos_axis = np.where(out_state < 2, out_state, -1).astype(np.int64)
    vel_out = np.array([int(np.flatnonzero(out_state == 3)[0]),
                        int(np.flatnonzero(out_state == 4)[0])], dtype=np.int64)
    s = scn.sensors
    std_of = {2: s.phi_std, 3: s.velocity_std, 4: s.velocity_std, 5: s.phidot_std}
    noise_std = np.array([std_of.get(int(j), 0.0) for j in out_state], dtype=np.float64)
    lim = scn.control.torque_limit
    gains = pid_gains(scn.control.poles)
    return Setup(
        R=len(models), n=n, p=p, r=r, q=q, N=scn.n_steps, dt=dt,
        ranging_every=round(1.0 / (scn.ranging.rate * dt)),
        latency_steps=round(scn.communication.latency / dt),
        models=tuple(models), groups=tuple(groups), gid=gid,
        timing=Timing(
            n_steps=scn.n_steps, dt=dt,
            sensor_every=round(1.0 / (s.rate * dt)),
            control_every=round(1.0 / (scn.control.rate * dt)),
            store_every=scn.simulation.store_every,
            alpha=filter_gain(dt, scn.diagnosis.filter_time_constant),
        ),
        plant=PlantMats(
            A0=stack_m(lambda m: m.A_parts()[0]), A1=stack_m(lambda m: m.A_parts()[1]),
            B0=stack_m(lambda m: m.B_affine()[0]), Bc=stack_m(lambda m: m.B_affine()[1]),
            Bs=stack_m(lambda m: m.B_affine()[2]), Dx=stack_m(lambda m: m.Dx),
            phi_i=phi_i, phidot_i=phidot_i,
        ),
        observer=ObserverMats(
            M=stack(lambda d: d.M), Ly=stack(lambda d: d.Ly),
            C=np.ascontiguousarray(np.asarray(d0.C, dtype=np.float64)),
            Py0=stack(lambda d: d.Py0), Py1=stack(lambda d: d.Py1),
            EB0=stack(lambda d: d.EB0), EBc=stack(lambda d: d.EBc), EBs=stack(lambda d: d.EBs),
            F0=stack(lambda d: d.F0), F1=stack(lambda d: d.F1), F2=stack(lambda d: d.F2),
            Psi=np.ascontiguousarray(np.stack(psis)),
            sigma=np.array([float(d.sigma) for d in designs]),
            phi_out=int(d0.phi_output),
            phidot_out=-1 if d0.phidot_output is None else int(d0.phidot_output),
        ),
        outputs=OutputMap(out_state=out_state, out_pos_axis=out_pos_axis, vel_out=vel_out),
        control=ControlParams(
            kp=float(gains.kp), ki=float(gains.ki), kd=float(gains.kd),
            fault_tolerant=bool(scn.control.fault_tolerant),
            u_max=math.inf if lim is None else float(lim),
            feedback_y=scn.control.feedback == "measurement",
            wrap_heading=scn.control.heading_error == "wrapped",
            lookahead=float(scn.control.lookahead) if scn.heading_law() == "path" else 0.0,
        ),
        gains=gains, noise_std=noise_std, design_time=design_time,
        notes=tuple(settle_notes),
    )
