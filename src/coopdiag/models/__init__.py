"""Plant models: linear state-space, large-scale systems, robots."""

from coopdiag.models.omni3 import Omni3, Omni3Params

__all__ = ["Omni3", "Omni3Params"]
