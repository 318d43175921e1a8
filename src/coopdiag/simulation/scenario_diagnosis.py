"""How a scenario diagnoses: ``[observer]`` (UIO + FAFE design) and ``[diagnosis]``
(residuals, thresholds, detection and isolation)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from coopdiag.simulation.config_model import NonNeg, Pos, ScenarioTable

__all__ = ["DiagnosisConfig", "ObserverConfig"]


class ObserverConfig(ScenarioTable):
    """``[observer]``: UIO (16)-(17) and FAFE (19)-(23) parameters (not given by the paper).

    Parameters
    ----------
    sigma : float
        FAFE parameter sigma of (20)-(21).
    mu : float
        FAFE parameter mu of (20).
    psi : float or list of float
        Learning rate Psi (a scalar times I, or its diagonal, one entry per actuator); with
        ``psi_scaling = "normalized"`` a rate in 1/s (see there).
    psi_scaling : {"normalized", "none"}
        ``"none"``: ``Psi = psi`` as given. ``"normalized"``: ``Psi = psi H^-1`` with
        ``H`` the heading average of ``N(phi)^T P N(phi)`` (``N = E F_x``): then the
        fault-error dynamics ``e_f' = -Psi N^T P (e' + sigma e)`` have the rate ``psi`` in
        every actuator direction. With a scalar Psi the three actuators of the Omni3, which
        all turn the robot alike (B's phi_dot row is ``[v2, v2, v2]``), converge at rates
        that differ by two orders of magnitude; normalizing also makes ``psi`` independent
        of the scale of the LMI solution ``P``.
    decay : float
        Decay rate imposed on the UIO error dynamics.
    poles : list of float, optional
        Eigenvalues of the UIO matrix M (one per state); default: the design's choice.
    n_phi : int
        Number of phi grid points of the FAFE LMI.
    phidot_max : float
        |phi_dot| range (rad/s) of the LPV design.
    max_settle : float
        Longest accepted 5 % settling time (s) of the observer's slowest mode, default
        1000. The slowest mode is the eigenvalue ``lambda`` with the largest real part of
        the linearized UIO + FAFE error dynamics at ``phi_dot = 0`` (24 headings; the
        matrices of the step-size check); its time constant is ``tau = -1 / Re lambda`` and
        its 5 % settling time ``ln(20) tau``. A run shorter than that settling time gets a
        warning in its notes; a design slower than ``max_settle`` is refused
        (:class:`~coopdiag.errors.SlowObserverError`), e.g. an invariant zero or a
        learning rate ``psi`` close to 0.
    """

    sigma: Pos = 2.0
    mu: Pos = 1.0
    psi: Pos | Annotated[list[Pos], Field(min_length=1)] = 1e-4
    psi_scaling: Literal["normalized", "none"] = "none"
    decay: NonNeg = 0.5
    poles: list[Annotated[float, Field(lt=0.0, allow_inf_nan=False)]] | None = None
    n_phi: Annotated[int, Field(ge=4)] = 24
    phidot_max: Pos = 10.0
    max_settle: Pos = 1000.0


class DiagnosisConfig(ScenarioTable):
    """``[diagnosis]``: residual evaluation, thresholds, detection and isolation.

    Parameters
    ----------
    threshold : float or "nominal"
        A fixed threshold on the filtered residual, or ``"nominal"``: set from a nominal run
        (same scenario without faults, seed + 1) by ``threshold_rule``.
    threshold_rule : {"mean_std", "quantile"}
        ``mean + threshold_k * std`` or ``threshold_margin * quantile(threshold_quantile)``
        of the nominal residual after the start-up.
    threshold_k, threshold_quantile, threshold_margin : float
    filter_time_constant : float
        Time constant (s) of the first-order low-pass applied to the output-error norm.
    persistence : float
        The residual must stay above the threshold this long (s) to raise an alarm.
    fault_threshold : float, list of float or "nominal"
        Per-actuator thresholds on ``|f_hat_j|`` (N m): one value for every actuator, one
        value per actuator, or ``"nominal"``: each robot's and actuator's own threshold set
        from the nominal run (as ``threshold``) by ``threshold_rule`` on ``|f_hat_j|``.
        Default 0.5 (10 % of the default fault magnitude 5).
    fault_persistence : float
        ``|f_hat_j|`` must stay above its threshold this long (s) to raise actuator
        ``j``'s alarm; default 0.05.
    isolation_window : float
        Window (s) after detection in which the actuators' alarms (or, with the argmax
        rules, the fault-estimate channels) are read.
    isolation : {"channels", "mean_abs", "peak_abs"}
        Isolation rule. ``"channels"`` (default): the actuators whose own alarm rises
        between the fault's onset and ``isolation_window`` after detection (several
        actuators, and faults on several robots, at once). ``"mean_abs"`` / ``"peak_abs"``:
        the one actuator with the largest mean or peak ``|f_hat_j|`` over the window (the
        older argmax rule: a second fault on a robot is blamed on the first one's
        actuator if that estimate is larger).
    settle_tolerance : float
        Relative band for the settling time of the fault estimate (0.05 = 5 %).
    startup : float
        Start-up time (s) excluded from the nominal error metrics and from alarms.
    recovery_time : float
        Time (s) after a fault ends during which alarms still belong to that fault.
    """

    threshold: Pos | Literal["nominal"] = 1.0
    threshold_rule: Literal["mean_std", "quantile"] = "mean_std"
    threshold_k: Pos = 6.0
    threshold_quantile: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.999
    threshold_margin: Pos = 2.0
    filter_time_constant: Pos = 0.1
    persistence: NonNeg = 0.05
    fault_threshold: Pos | Annotated[list[Pos], Field(min_length=1)] | Literal["nominal"] = 0.5
    fault_persistence: NonNeg = 0.05
    isolation_window: Pos = 1.0
    isolation: Literal["channels", "mean_abs", "peak_abs"] = "channels"
    settle_tolerance: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.05
    startup: NonNeg = 5.0
    recovery_time: NonNeg = 2.0



