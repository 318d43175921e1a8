"""Helpers shared by the cooperation tests."""

import numpy as np
from scipy.optimize import least_squares


def truth_minimum(A, P, D, X, sigma):
    """The range cost's minimum nearest the truth (scipy, started there) and its chi-square.

    The independent reference of the integrity tests: positions (k, 2) and chi2.
    """
    def resid(x):
        nodes = np.vstack([A, x.reshape(-1, 2)])
        return (np.hypot(*(nodes[P[:, 0]] - nodes[P[:, 1]]).T) - D) / sigma

    sol = least_squares(resid, X.ravel(), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return sol.x.reshape(-1, 2), 2.0 * sol.cost
