"""coopdiag.cooperation: neighbourhood, ranging, cooperative localization (paper §4, §5.3)."""

from coopdiag.cooperation.localization import (
    DENSE_MAX_ROBOTS,
    LocalizationProblem,
    LocalizationResult,
    crlb,
    localize,
)

__all__ = [
    "DENSE_MAX_ROBOTS",
    "LocalizationProblem",
    "LocalizationResult",
    "crlb",
    "localize",
]
