"""What a Case-3 bend keeps: the curvature coordinate whose difference does not change.

With both segments soft, each LU's wheel bends both segments at once (Case 3). In the exact
model the two curvature rows of the Jacobian are equal, so a Case-3 bend keeps
``kappa1 - kappa2``. In the paper's log-spiral model the rows are ``K_3(kappa1)`` and
``K_3(kappa2)`` (:func:`~twosr_mpc.model.spiral.curvature_rate_sym`), which differ once the
curvatures do: ``d kappa_j / K_3(kappa_j)`` is the same for both, so a Case-3 bend keeps
``phi(kappa1) - phi(kappa2)`` with

    phi(kappa) = integral from 0 to kappa of K_3(0) / K_3(s) ds,

an odd, increasing function with ``phi'(0) = 1`` and ``0 < phi' <= 1`` (``K_3`` grows with
``|kappa|``), so ``phi`` is in the units of a curvature and ``|phi(a) - phi(b)| <= |a - b|``.
For the exact model ``phi`` is the identity.

:class:`Case3Invariant` tabulates ``phi`` once per robot and model from the model's own
Jacobian (the CasADi Function the plant integrates), on :data:`GRID_POINTS` points up to
:data:`GRID_SPAN` times the curvature limit ``2 pi / l`` (and :data:`NEAR_POINTS` more near zero,
where ``|kappa l|`` is smoothed), by the trapezoid rule, and evaluates
it and its inverse by linear interpolation (beyond the grid, linearly with the end slope).
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.optimize import brentq

from twosr_mpc.config.params import Robot
from twosr_mpc.model.kinematics import check_model, get_kinematics

__all__ = ["Case3Invariant", "case3_invariant", "GRID_POINTS", "GRID_SPAN", "NEAR_POINTS"]

#: Points of the tabulated coordinate on ``[0, GRID_SPAN * 2 pi / l]``.
GRID_POINTS = 8193

#: Points of the table between zero and where the smoothing of ``|kappa l|`` has faded.
NEAR_POINTS = 512

#: The table's reach, in multiples of the curvature limit ``2 pi / l``.
GRID_SPAN = 1.5


class Case3Invariant:
    """The coordinate ``phi`` of each curvature whose difference a Case-3 bend keeps.

    Parameters
    ----------
    robot : Robot
    model : {"exact", "paper"}

    Attributes
    ----------
    identity : bool
        Whether ``phi`` is the identity (the exact model): callers may then use the curvatures
        themselves.
    """

    def __init__(self, robot: Robot, model: str = "exact") -> None:
        self.model = check_model(model)
        self.identity = self.model == "exact"
        if self.identity:
            return
        kin = get_kinematics(robot, self.model)
        top = GRID_SPAN * robot.geometry.kappa_max_per_m
        # denser where |kappa l| is smoothed (within some 50 eps of zero), then uniform
        near = min(50.0 * robot.spiral.abs_smoothing_rad / robot.geometry.segment_length_m,
                   0.5 * top)
        kappa = np.concatenate((np.linspace(0.0, near, NEAR_POINTS, endpoint=False),
                                np.linspace(near, top, GRID_POINTS)))
        qs = np.zeros((kappa.size, 5))
        qs[:, 3] = kappa
        jac = kin.jacobian_batch(qs, np.ones((kappa.size, 2)))
        rate = np.abs(jac[:, 3, 0])  # K_3(kappa1) per unit speed of LU1's wheel
        slope = rate[0] / rate  # phi'
        steps = 0.5 * (slope[1:] + slope[:-1]) * np.diff(kappa)
        phi = np.concatenate(([0.0], np.cumsum(steps)))
        self._kappa, self._phi, self._slope = kappa, phi, slope

    def phi(self, kappa: float | np.ndarray) -> float | np.ndarray:
        """``phi(kappa)`` (1/m), elementwise."""
        if self.identity:
            return kappa
        return _odd_table(kappa, self._kappa, self._phi, self._slope[-1])

    def inverse(self, phi: float | np.ndarray) -> float | np.ndarray:
        """The curvature whose coordinate is ``phi`` (1/m), elementwise."""
        if self.identity:
            return phi
        return _odd_table(phi, self._phi, self._kappa, 1.0 / self._slope[-1])

    def partner(self, kappa_b: float, target_a: float, target_b: float) -> float:
        """The curvature of segment a that differs from ``kappa_b`` as ``target_a`` does from
        ``target_b``: the Case-3 bend from (that, ``kappa_b``) reaches the targets."""
        if self.identity:
            return kappa_b + target_a - target_b
        return float(self.inverse(self.phi(kappa_b) + self.phi(target_a) - self.phi(target_b)))

    def centred(self, kappa: np.ndarray, target: np.ndarray) -> np.ndarray:
        """The curvatures a Case-3 bend from ``kappa`` reaches with the two errors equal and
        opposite (their mean zero): the point of its path centred on ``target``."""
        if self.identity:
            return kappa + 0.5 * ((target[0] - kappa[0]) + (target[1] - kappa[1]))
        p = np.asarray(self.phi(np.asarray(kappa, dtype=float)))

        def mean_error(s: float) -> float:
            return float(np.sum(np.asarray(self.inverse(p + s)) - target))

        # mean_error grows with s, by at least 2 |ds| (phi' <= 1): the largest error brackets
        # its root
        span = float(np.max(np.abs(np.asarray(target) - kappa))) + 1.0
        s = brentq(mean_error, -span, span, xtol=1e-12)
        return np.asarray(self.inverse(p + s), dtype=float)


def _odd_table(x: float | np.ndarray, xs: np.ndarray, ys: np.ndarray,
               end_slope: float) -> float | np.ndarray:
    """The odd function tabulated as ys over xs >= 0, linear between the points and with
    ``end_slope`` beyond the last."""
    v = np.asarray(x, dtype=float)
    a = np.abs(v)
    out = np.where(a > xs[-1], ys[-1] + end_slope * (a - xs[-1]), np.interp(a, xs, ys))
    out = np.sign(v) * out
    return float(out) if out.ndim == 0 else out


@functools.lru_cache(maxsize=16)
def case3_invariant(robot: Robot, model: str = "exact") -> Case3Invariant:
    """The shared :class:`Case3Invariant` of a robot and model (built on first use)."""
    return Case3Invariant(robot, check_model(model))
