"""Plant models: linear state-space, large-scale systems, robots."""

from coopdiag.models.kinematic import KinematicOmni, KinematicRobot, KinematicUnicycle
from coopdiag.models.lss import LargeScaleSystem
from coopdiag.models.omni3 import Omni3, Omni3Params
from coopdiag.models.robot import AffineLPVRobot, RobotModel
from coopdiag.models.statespace import LinearModel, as_abc, as_ac
from coopdiag.models.unicycle import Unicycle, UnicycleParams

__all__ = [
    "AffineLPVRobot",
    "KinematicOmni",
    "KinematicRobot",
    "KinematicUnicycle",
    "LargeScaleSystem",
    "LinearModel",
    "Omni3",
    "Omni3Params",
    "RobotModel",
    "Unicycle",
    "UnicycleParams",
    "as_abc",
    "as_ac",
]
