"""Decisions on an estimated configuration: what a planner may tell apart from the estimate's
own noise.

Under the camera the configuration is an estimate with a covariance
(:attr:`~twosr_mpc.loop.interfaces.Estimate.q_covariance`). Two rules, shared by every planner
so that the comparison stays fair, with ``z`` = :data:`DECISION_Z` standard deviations:

* **an error within the noise is not acted on** (:func:`deadband`): a coordinate whose error is
  within ``z sigma`` of zero counts as zero error, since the estimate cannot tell it from zero.
  For a curvature sigma is at least the estimator's resolution of a soft curvature
  (:attr:`~twosr_mpc.loop.interfaces.Estimate.soft_curvature_sigma`), even while the segment is
  rigid and its curvature well known: only a bend can change it, and an error the bend could
  not see is not worth a heating cycle (chasing one, greedy melted each segment in turn for
  ever on paper-3);
* **within tolerance only with confidence** (:func:`confidently_within`): each part of the
  task error plus ``z`` of its standard deviation within its tolerance.

With the exact configuration (no covariance) sigma is zero and both are the plain rules.
"""

from __future__ import annotations

import math

import numpy as np

from twosr_mpc.config.params import Tolerances
from twosr_mpc.config.tasks import error_vector, task_error

__all__ = ["DECISION_Z", "deadband", "confidently_within", "q_sigma", "decision_sigma"]

#: Standard deviations of an estimate a decision keeps as its margin (one-sided 97.7 % for a
#: normal error).
DECISION_Z = 2.0


def q_sigma(covariance: np.ndarray | None) -> np.ndarray:
    """Each coordinate's standard deviation, shape (5,): zeros without a covariance."""
    if covariance is None:
        return np.zeros(5)
    return np.sqrt(np.clip(np.diag(np.asarray(covariance, dtype=float)), 0.0, None))


def decision_sigma(covariance: np.ndarray | None, soft_curvature_sigma: float = 0.0) -> np.ndarray:
    """The standard deviations a dead-band uses, shape (5,): each coordinate's
    (:func:`q_sigma`), the curvatures' at least ``soft_curvature_sigma``. Zeros without a
    covariance (the exact configuration)."""
    s = q_sigma(covariance)
    if covariance is not None:
        s[3:] = np.maximum(s[3:], float(soft_curvature_sigma))
    return s


def deadband(e: np.ndarray, sigma: np.ndarray, z: float = DECISION_Z) -> np.ndarray:
    """The error ``e`` with every coordinate within ``z sigma`` of zero set to zero."""
    out = np.array(e, dtype=float)
    out[np.abs(out) <= z * np.asarray(sigma, dtype=float)] = 0.0
    return out


def confidently_within(q: np.ndarray, target: np.ndarray, sigma: np.ndarray, tol: Tolerances,
                       z: float = DECISION_Z) -> bool:
    """Whether the estimate q is within the tolerances of ``target`` with ``z`` standard
    deviations to spare: position (the larger of the x and y deviations), heading and each
    curvature."""
    s = np.asarray(sigma, dtype=float)
    if not np.any(s):
        return task_error(q, target).within(tol)
    e = error_vector(q, target)
    return bool(math.hypot(e[0], e[1]) + z * max(s[0], s[1]) <= tol.position_m
                and abs(e[2]) + z * s[2] <= tol.orientation_rad
                and abs(e[3]) + z * s[3] <= tol.curvature_per_m
                and abs(e[4]) + z * s[4] <= tol.curvature_per_m)
