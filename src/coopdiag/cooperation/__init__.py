"""coopdiag.cooperation: neighbourhood, ranging, cooperative localization (paper §4, §5.3)."""

from coopdiag.cooperation.integrity import STATUS_MESSAGES, STATUS_NAMES
from coopdiag.cooperation.localization import (
    DENSE_MAX_ROBOTS,
    LocalizationProblem,
    LocalizationResult,
    crlb,
    localize,
)
from coopdiag.cooperation.neighborhood import neighbor_pairs, neighbors
from coopdiag.cooperation.ranging import (
    RangingConfig,
    measure_ranges,
    paper_pairs,
    range_pairs_from_adjacency,
)
from coopdiag.cooperation.selection import NeighborSelection, select_neighbors

__all__ = [
    "DENSE_MAX_ROBOTS",
    "STATUS_MESSAGES",
    "STATUS_NAMES",
    "LocalizationProblem",
    "LocalizationResult",
    "NeighborSelection",
    "RangingConfig",
    "crlb",
    "localize",
    "measure_ranges",
    "neighbor_pairs",
    "neighbors",
    "paper_pairs",
    "range_pairs_from_adjacency",
    "select_neighbors",
]
