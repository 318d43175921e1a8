"""Observers: unknown-input observer (16)–(17), fast adaptive fault estimation (19)–(23).

``design_uio`` / ``design_fafe`` for LTI models, ``design_robot_observer`` for an LPV robot
(scheduled UIO gain, ``F(φ)``), the online equations (``observer_rhs``, ``step_rk4``), and
baselines (Luenberger observer, conventional adaptive estimator). cvxpy is imported only in
:mod:`coopdiag.observers.lmi`.
"""

from coopdiag.observers.baselines import (
    AFEDesign,
    LuenbergerDesign,
    design_afe,
    design_luenberger,
    design_robot_luenberger,
)
from coopdiag.observers.fafe import FAFEDesign, design_fafe, xi_matrix
from coopdiag.observers.online import (
    ObserverDesign,
    OnlineForm,
    StepSizeError,
    check_step_size,
    initial_state,
    observer_eigenvalues,
    observer_outputs,
    observer_rhs,
    online_form,
    rk4_amplification,
    step_rk4,
)
from coopdiag.observers.robot import (
    ObserverConditions,
    RobotObserverDesign,
    design_robot_observer,
    observer_conditions,
)
from coopdiag.observers.settle import SettleReport, settle_check
from coopdiag.observers.uio import (
    UIOConditions,
    UIODesign,
    design_uio,
    invariant_zeros,
    uio_conditions,
)

__all__ = [
    "AFEDesign",
    "FAFEDesign",
    "LuenbergerDesign",
    "ObserverConditions",
    "ObserverDesign",
    "OnlineForm",
    "RobotObserverDesign",
    "SettleReport",
    "StepSizeError",
    "UIOConditions",
    "UIODesign",
    "check_step_size",
    "design_afe",
    "design_fafe",
    "design_luenberger",
    "design_robot_luenberger",
    "design_robot_observer",
    "design_uio",
    "initial_state",
    "invariant_zeros",
    "observer_conditions",
    "observer_eigenvalues",
    "observer_outputs",
    "observer_rhs",
    "online_form",
    "rk4_amplification",
    "settle_check",
    "step_rk4",
    "uio_conditions",
    "xi_matrix",
]
