"""The structural checks of the robot observer: measured scheduling, UIO and FAFE conditions.

What :func:`coopdiag.observers.robot.design_robot_observer` and
:func:`~coopdiag.observers.robot.observer_conditions` evaluate before any LMI is solved
(that module's docstring, step 1), and the hints their errors give.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from coopdiag._validation import as_matrix, svd_rank
from coopdiag.errors import (
    ArgumentError,
    InfeasibleLMIError,
    MissingMeasurementError,
    UIOConditionError,
)
from coopdiag.models.robot import RobotModel
from coopdiag.observers.fafe import fafe_structure
from coopdiag.observers.uio import invariant_zeros, uio_conditions

__all__: list[str] = []

FloatArray = NDArray[np.float64]


def _direct_output(C: FloatArray, state: int) -> int | None:
    """Index of a row of C equal to the unit vector of ``state`` (to 1e-12), else None."""
    target = np.zeros(C.shape[1])
    target[state] = 1.0
    for i, row in enumerate(C):
        if np.max(np.abs(row - target)) <= 1e-12:
            return i
    return None


def _state_names(model: RobotModel, n: int) -> list[str]:
    names = getattr(model, "state_names", None)
    return list(names) if names is not None and len(names) == n else [f"x[{i}]" for i in range(n)]


def _validate_model(model: RobotModel) -> tuple[FloatArray, ...]:
    for attr in ("A_parts", "B_affine", "Dx", "phi_index", "phidot_index", "n_states"):
        if not hasattr(model, attr):
            raise ArgumentError(
                f"model: expected a robot with A_parts(), B_affine(), Dx, phi_index, "
                f"phidot_index, n_states (like coopdiag.Omni3); {type(model).__name__} has "
                f"no {attr!r}"
            )
    n = int(model.n_states)
    A0, A1 = model.A_parts()
    A0 = as_matrix(A0, "A0", rows=n, cols=n)
    A1 = as_matrix(A1, "A1", rows=n, cols=n)
    B0, Bc, Bs = (as_matrix(b, name, rows=n) for b, name in zip(model.B_affine(),
                                                              ("B0", "Bc", "Bs"), strict=True))
    Dx = as_matrix(model.Dx, "Dx", rows=n)
    return A0, A1, B0, Bc, Bs, Dx


def _structure(
    model: RobotModel,
    C: FloatArray,
    n_phi: int,
    phidot_max: float,
    n_phidot: int,
) -> tuple[dict[str, bool], dict[str, Any], list[str], list[str], dict[str, Any]]:
    """Evaluate every condition; return holds, values, reasons, failure kinds, extras."""
    A0, A1, B0, Bc, Bs, Dx = _validate_model(model)
    n = A0.shape[0]
    names = _state_names(model, n)
    holds: dict[str, bool] = {}
    values: dict[str, Any] = {}
    reasons: list[str] = []
    kinds: list[str] = []  # "uio", "measurement", "schedule", "fafe"
    extras: dict[str, Any] = {}

    # 1. UIO conditions at each phidot of the grid (0 first)
    phidots = np.unique(np.concatenate([[0.0], np.linspace(-phidot_max, phidot_max, n_phidot)]))
    cond0 = uio_conditions(A0, C, Dx, state_names=names)
    worst = cond0
    worst_w = 0.0
    for w in phidots:
        cw = uio_conditions(A0 + w * A1, C, Dx, state_names=names)
        if not cw.ok and worst.ok:
            worst, worst_w = cw, float(w)
    for k, v in worst.holds.items():
        holds[k] = v
    for k, v in cond0.values.items():
        if k not in ("n", "p"):
            values[k] = v
    if not worst.ok:
        kinds.append("uio")
        where = "" if worst_w == 0.0 else f" (at phi_dot = {worst_w:g})"
        reasons.extend(r + where for r in worst.reasons)
    extras["cond0"] = cond0

    # 2. scheduling variables measured directly
    phi_out = _direct_output(C, int(model.phi_index))
    phidot_out = _direct_output(C, int(model.phidot_index))
    holds["phi and phi_dot measured"] = phi_out is not None and phidot_out is not None
    values["phi_output"] = -1 if phi_out is None else phi_out
    values["phidot_output"] = -1 if phidot_out is None else phidot_out
    if phi_out is None or phidot_out is None:
        kinds.append("measurement")
        miss = [names[i] for i, o in ((model.phi_index, phi_out),
                                      (model.phidot_index, phidot_out)) if o is None]
        reasons.append(
            f"the scheduling variable(s) {', '.join(miss)} are not measured directly (no row "
            "of C is their unit vector): F(phi) and P_y(phi_dot) need them"
        )
    extras["phi_out"], extras["phidot_out"] = phi_out, phidot_out

    # E and Ly (defined when the rank conditions hold)
    E, Ly = cond0.E, cond0.Ly
    r = B0.shape[1]
    phis = 2 * np.pi * np.arange(n_phi) / n_phi
    Bs_grid = [B0 + np.cos(f) * Bc + np.sin(f) * Bs for f in phis]
    rank_CF = min(svd_rank(C @ Bk)[0] for Bk in Bs_grid)
    values["rank(C F_x)"] = rank_CF
    values["r"] = r
    if E is not None:
        # 3. M constant by scheduling: E A1 = K1_1 C solvable
        K11 = E @ A1 @ np.linalg.pinv(C)
        res = float(np.linalg.norm(K11 @ C - E @ A1, 2))
        values["||E A1 - K1_1 C||"] = res
        sched_ok = res <= 1e-9 * max(1.0, float(np.linalg.norm(A1, 2)))
        holds["M constant (E A1 in row space of C)"] = sched_ok
        if not sched_ok:
            kinds.append("schedule")
            reasons.append(
                f"M cannot be held constant: E A1 is not in the row space of C (residual "
                f"{res:.3g}); measure the states A1 acts on"
            )
        extras["K11"] = K11
        # 4. structure of (19)
        st = fafe_structure(C, [E @ Bk for Bk in Bs_grid],
                            min(svd_rank(Bk)[0] for Bk in Bs_grid))
        values["rank(C E F_x)"] = st["rank(C E F_x)"]
        values["rank(F_x)"] = st["rank(F_x)"]
        holds["rank(C E F_x) = r"] = bool(st["ok"])
        if not st["ok"]:
            kinds.append("fafe")
            reasons.append(f"{st['reason']} (rank(C F_x) = {rank_CF})")
    else:
        holds["M constant (E A1 in row space of C)"] = False
        holds["rank(C E F_x) = r"] = False
        if rank_CF < r:
            kinds.append("fafe")
            reasons.append(
                f"rank(C F_x) = {rank_CF} < {r}: (19) cannot hold with these outputs; measure "
                "the states the faults drive"
            )
    holds["rank(C F_x) = r"] = rank_CF >= r
    extras["E"], extras["Ly"] = E, Ly
    if kinds and kinds != ["schedule"]:
        hint = _measurement_hint(model, C, phidot_max)
        if hint:
            reasons.append("Fix: " + hint)
            values["fix"] = hint
    return holds, values, reasons, kinds, extras


def _structural_score(model: RobotModel, C: FloatArray, mats: tuple[FloatArray, ...],
                      phidots: FloatArray, phis: FloatArray) -> int:
    """Number of unmet structural conditions, counted with multiplicity (0 = all hold)."""
    A0, A1, B0, Bc, Bs, Dx = mats
    score = 0
    for w in phidots:
        z = invariant_zeros(A0 + w * A1, Dx, C)
        score += A0.shape[0] + 1 if np.any(~np.isfinite(z)) else int(np.sum(z.real >= -1e-8))
    score += sum(_direct_output(C, int(i)) is None for i in (model.phi_index, model.phidot_index))
    rank_D = svd_rank(Dx)[0]
    if svd_rank(C @ Dx)[0] < rank_D:
        return int(score + rank_D + B0.shape[1])
    E = np.eye(C.shape[1]) - Dx @ np.linalg.pinv(C @ Dx) @ C
    rk = min(svd_rank(C @ E @ (B0 + np.cos(f) * Bc + np.sin(f) * Bs))[0] for f in phis)
    return int(score + B0.shape[1] - rk)


def _measurement_hint(model: RobotModel, C: FloatArray, phidot_max: float) -> str:
    """Greedy: which states to measure (unit rows added to C) so every structural condition
    of the robot observer holds; '' if none found."""
    mats = _validate_model(model)
    n = mats[0].shape[0]
    names = _state_names(model, n)
    phidots = np.array([0.0, -phidot_max, phidot_max])
    phis = 2 * np.pi * np.arange(8) / 8
    measured = {i for i in range(n) if _direct_output(C, i) is not None}
    chosen: list[int] = []
    Ccur = C
    score = _structural_score(model, Ccur, mats, phidots, phis)
    while score > 0:
        trials = [
            (_structural_score(model, np.vstack([Ccur, np.eye(n)[i]]), mats, phidots, phis), i)
            for i in range(n) if i not in measured and i not in chosen
        ]
        if not trials:
            return ""
        best, i = min(trials)
        chosen.append(i)
        Ccur = np.vstack([Ccur, np.eye(n)[i]])
        score = best
    if not chosen:
        return ""
    what = [names[i] for i in sorted(chosen)]
    pos = set(getattr(model, "position_indices", ()))
    notes = []
    if pos & set(chosen):
        notes.append("the position from cooperative localization")
    if int(model.phidot_index) in chosen:
        notes.append(f"{names[model.phidot_index]} from a gyro")
    msg = "measuring " + ", ".join(what) + " as well makes every structural condition hold"
    if notes:
        msg += " (" + " and ".join(notes) + ")"
    return msg


def _raise_for(kinds: list[str], reasons: list[str]) -> None:
    msg = "robot observer (UIO (16)-(17) + FAFE (19)-(23)) cannot be built: " + " ".join(
        r.rstrip(".") + "." for r in reasons
    )
    if "uio" in kinds or "schedule" in kinds:
        raise UIOConditionError(msg)
    if "measurement" in kinds:
        raise MissingMeasurementError(msg)
    raise InfeasibleLMIError(msg)


def _check_grid_args(n_phi: int, phidot_max: float, verify_n_phi: int,
                     verify_n_phidot: int) -> None:
    for name, v, lo in (("n_phi", n_phi, 3), ("verify_n_phi", verify_n_phi, 3),
                        ("verify_n_phidot", verify_n_phidot, 1)):
        if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < lo:
            raise ArgumentError(f"{name}: expected an integer >= {lo}, received {v!r}")
    if not (np.isfinite(phidot_max) and phidot_max >= 0):
        raise ArgumentError(
            f"phidot_max: expected a finite number >= 0, received {phidot_max!r}"
        )
