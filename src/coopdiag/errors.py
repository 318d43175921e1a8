"""Exceptions raised by coopdiag.

Every error says what was wrong and what would fix it. Errors about the *shape or value*
of an argument also subclass :class:`ValueError`, so generic callers can catch them.
"""

from __future__ import annotations

__all__ = [
    "ArgumentError",
    "CampaignInterrupted",
    "CoopdiagError",
    "DegenerateGeometryError",
    "DimensionError",
    "FolderLockedError",
    "InfeasibleLMIError",
    "IntegrityError",
    "LogFormatError",
    "LogWarning",
    "MissingMeasurementError",
    "NotLocalizableError",
    "NotObservableError",
    "ObservabilityWarning",
    "ResourceLimitError",
    "ScenarioError",
    "SchedulerError",
    "SlowObserverError",
    "SolverError",
    "StepSizeError",
    "UIOConditionError",
    "is_input_error",
]


class CoopdiagError(Exception):
    """Base class of every error raised on purpose by coopdiag."""


class DimensionError(CoopdiagError, ValueError):
    """An array has the wrong shape, or contains NaN/inf where finite values are needed."""


class ArgumentError(CoopdiagError, ValueError):
    """An option value is not one the function accepts (a name, a number, a type).

    Examples: ``solver="fast"``, ``tol=-1``, ``max_iter=0``, ``max_iter=True``,
    ``two_phase="no"``, an object of the wrong type where a configuration is expected, an
    array that is not numbers (``distances="abc"``). Shapes and non-finite array entries
    are a :class:`DimensionError` instead. Deliberately *not* a subclass of
    :class:`DimensionError`: before this class existed such values raised
    ``DimensionError``; callers that caught them should catch :class:`ArgumentError`, or
    ``ValueError`` / :class:`CoopdiagError` for both (docs/architecture.md, "Errors").
    """


class NotObservableError(CoopdiagError, ValueError):
    """A model is not observable (or detectable) where the computation needs it to be."""


class NotLocalizableError(CoopdiagError, ValueError):
    """The range equations do not determine some robot's position."""


class DegenerateGeometryError(NotLocalizableError):
    """Anchors (beacons) are collinear or coincident, so positions are ambiguous."""


class UIOConditionError(CoopdiagError, ValueError):
    """An existence condition of the unknown-input observer (16)-(17) fails."""


class InfeasibleLMIError(CoopdiagError):
    """An LMI problem is infeasible, or its solution fails the a-posteriori check."""


class SolverError(CoopdiagError):
    """A numerical solver failed for a reason other than certified infeasibility."""


class SlowObserverError(CoopdiagError, ValueError):
    """The observer's slowest mode settles more slowly than the accepted ``max_settle``."""


class StepSizeError(CoopdiagError, ValueError):
    """The fixed step is too large: the RK4-discretized observer (or plant) is unstable."""


class MissingMeasurementError(CoopdiagError, ValueError):
    """A measurement the computation needs was not provided (or is NaN)."""


class ScenarioError(CoopdiagError, ValueError):
    """A scenario file or object is invalid; the message lists every problem."""


class LogFormatError(CoopdiagError, ValueError):
    """A recorded log cannot be read as the team file describes it.

    Raised for a corrupt or truncated bag, a topic of the team file that is not in the log
    (the message lists the topics that are), a message type without a reader or without a
    definition, a table with missing columns, or a log in which no robot is heard.
    """


class LogWarning(UserWarning):
    """Something in a recorded log was dropped or looks wrong but reading went on.

    Examples: ranges to node ids the team file does not name, a robot never heard while
    others are, gaps in a stream, a clock that jumped back. Every such message is also
    kept in :attr:`coopdiag.fusion.TeamLog.notes`.
    """

class FolderLockedError(CoopdiagError):
    """An output or campaign folder is in use by another coopdiag process (it holds the lock)."""


class ResourceLimitError(CoopdiagError):
    """A request would need more memory than its limit allows; refused before any work.

    Raised by :meth:`coopdiag.LocalizationProblem.solve` and :func:`coopdiag.localize`
    when the estimated peak memory of the batch exceeds ``max_bytes``; the message gives
    the estimate, the limit, the largest batch within it and the options that raise it
    (docs/operations.md, "Limits"). An input error for :func:`is_input_error` (the
    command line exits 2), but not a :class:`ValueError`: every value is valid, the
    request is too large.
    """


class IntegrityError(CoopdiagError, ValueError):
    """A stored file does not match its manifest, or is damaged (truncated, empty, not JSON)."""


class SchedulerError(CoopdiagError, ValueError):
    """A Dask scheduler address is malformed, unreachable, not Dask, or not secured."""


class ObservabilityWarning(UserWarning):
    """An observability decision is numerically unreliable, or two routes disagree.

    Raised (as a warning) by :func:`coopdiag.observability` when a kept singular value lies
    close to its tolerance and by :func:`coopdiag.pbh_unobservable_modes` when the PBH
    test and the staircase disagree; the text names the step, the value and the fix.
    """


class LocalizabilityWarning(UserWarning):
    """A localizability search was cut short: some candidate mirror groups were not examined.

    Raised (as a warning) when a range network has more robot groups attached through 3
    or more nodes than :data:`coopdiag.analysis.mirror_groups.MAX_GROUPS`: the text gives the count
    dropped. The groups attached through 2 nodes (exact mirrors) are never dropped.
    """


class CampaignFailedError(CoopdiagError, ValueError):
    """Every run of a Monte-Carlo campaign failed; the message gives the first run's error.

    Raised by :meth:`coopdiag.workflows.Campaign.run` instead of a summary with no values
    (a fault or robot kind registered at run time that the workers do not know, a scenario
    no run can simulate).
    """


class CampaignInterrupted(KeyboardInterrupt):
    """Ctrl-C during a Monte-Carlo campaign; the message says how many runs are saved.

    A :class:`KeyboardInterrupt` (not a :class:`CoopdiagError`: ``except Exception`` must
    not swallow a Ctrl-C), raised by :meth:`coopdiag.workflows.Campaign.run` with
    ``saved`` of ``total`` runs stored in ``folder``; the same call resumes the campaign.
    """

    def __init__(self, message: str, *, saved: int, total: int, folder: str) -> None:
        super().__init__(message)
        self.saved = saved
        self.total = total
        self.folder = folder


def is_input_error(exc: BaseException) -> bool:
    """Whether ``exc`` is about the input (what the command line exits 2 for), not a bug.

    A :class:`FolderLockedError`, a :class:`ResourceLimitError` (a request beyond a
    limit), or a :class:`CoopdiagError` that is a ``ValueError`` (an argument, a shape, a
    scenario, a log, ...) or an :class:`InfeasibleLMIError` (the observer parameters
    admit no design).
    """
    return isinstance(exc, FolderLockedError | ResourceLimitError) or (
        isinstance(exc, CoopdiagError) and isinstance(exc, (ValueError, InfeasibleLMIError)))
