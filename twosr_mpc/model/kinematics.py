"""Hybrid soft-rigid differential kinematics q_dot = J(q, sigma) v (eqs. 13-18), in two variants.

``exact`` (default)
    Constant-curvature geometry differentiated with CasADi. A soft segment is bent by one LU's
    lateral wheel while the other LU (Case 2, Case 3) or the body (Case 1) stays still; the
    wheel's rolling speed equals its contact point's velocity along its heading, so
    ``kappa_dot = +-v / lever`` with ``lever = e_i . d p_wi / d kappa`` (m^2). Where the lever
    vanishes the wheel cannot bend the segment: the rate is bounded by
    ``kinematics.singular_lever_m2`` and :func:`integrate` stops with status ``"singular"``.
``paper``
    The paper's log-spiral fits (:mod:`twosr_mpc.model.spiral`), typos corrected
    (docs/design.md §3).

Columns of J: ``v = [v1, v2, u0, v0, r0]``; rows: ``q = [x, y, phi, kappa1, kappa2]``. With
sigma = (s1, s2) the mode indicators are products (f10 = s1 (1 - s2), ...), so the same CasADi
Function serves a planner that treats sigma as a decision variable.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from twosr_mpc.config.params import Robot
from twosr_mpc.errors import InputError, require_number
from twosr_mpc.model.geometry import (
    end_frames_sym,
    to_world_sym,
    wheel_headings_sym,
    wheel_positions_body_sym,
)
from twosr_mpc.model.modes import MODES, as_q, as_sigma, as_v, curvature_limit
from twosr_mpc.model.spiral import (
    body_position_derivative_sym,
    curvature_rate_sym,
    heading_rate_sym,
)

__all__ = [
    "MODELS",
    "check_model",
    "rk4_step",
    "MAX_INTEGRATION_STEPS",
    "LEVERS",
    "Kinematics",
    "get_kinematics",
    "jacobian",
    "jacobian_batch",
    "bend_levers",
    "Trajectory",
    "integrate",
    "simulate",
]

MODELS = ("exact", "paper")

#: Most RK4 steps one :func:`integrate` call may take (duration / dt): ~10 s of CasADi calls and
#: 40 MB of trajectory; more is a typo in the duration or the step.
MAX_INTEGRATION_STEPS = 1_000_000

#: Which soft-state column each entry of :func:`bend_levers` belongs to: (mode, input index).
LEVERS: tuple[tuple[tuple[int, int], int], ...] = (
    ((1, 0), 0),  # VSS1 soft, LU1 drives (Case 1): body still
    ((1, 0), 1),  # VSS1 soft, LU2 drives (Case 2): LU1 still
    ((0, 1), 0),  # VSS2 soft, LU1 drives (Case 2): LU2 still
    ((0, 1), 1),  # VSS2 soft, LU2 drives (Case 1): body still
    ((1, 1), 0),  # both soft, LU1 drives (Case 3): LU2 still
    ((1, 1), 1),  # both soft, LU2 drives (Case 3): LU1 still
)

# How each soft column bends: (still part: 0 body / 1 LU1 / 2 LU2, driven wheel, d kappa / d s).
_EXACT_CASES = {
    ((1, 0), 0): (0, 1, (1.0, 0.0)),
    ((1, 0), 1): (1, 3, (1.0, 0.0)),
    ((0, 1), 0): (2, 1, (0.0, 1.0)),
    ((0, 1), 1): (0, 3, (0.0, 1.0)),
    ((1, 1), 0): (2, 1, (1.0, 1.0)),
    ((1, 1), 1): (1, 3, (1.0, 1.0)),
}


def check_model(model: str) -> str:
    """``model`` if it is one of :data:`MODELS`, else an InputError naming the choices."""
    if model not in MODELS:
        raise InputError(f"unknown model {model!r}: choose one of {', '.join(MODELS)}")
    return model


def _mode_flags(sigma):
    s1, s2 = sigma[0], sigma[1]
    return {
        (0, 0): (1 - s1) * (1 - s2),
        (0, 1): (1 - s1) * s2,
        (1, 0): s1 * (1 - s2),
        (1, 1): s1 * s2,
    }


def _rigid_block(q, flags):
    c, s = ca.cos(q[2]), ca.sin(q[2])
    r = flags[(0, 0)]
    zero = ca.SX(1, 1)
    return ca.vertcat(
        ca.horzcat(r * c, -r * s, zero),
        ca.horzcat(r * s, r * c, zero),
        ca.horzcat(zero, zero, r),
        ca.SX(2, 3),
    )


def _anchored_pose(q, still: int, kappa_new, robot: Robot):
    """Body pose when LU `still`'s end frame keeps its current world pose and segment `still`
    takes the curvature kappa_new."""
    g = robot.geometry
    frames_now = end_frames_sym(q[3], q[4], g)
    xj, yj, thj = frames_now[still - 1]
    c, s = ca.cos(q[2]), ca.sin(q[2])
    xw = q[0] + c * xj - s * yj
    yw = q[1] + s * xj + c * yj
    thw = q[2] + thj
    k1 = kappa_new if still == 1 else q[3]
    k2 = kappa_new if still == 2 else q[4]
    xn, yn, thn = end_frames_sym(k1, k2, g)[still - 1]
    phi = thw - thn
    c2, s2 = ca.cos(phi), ca.sin(phi)
    return ca.vertcat(xw - (c2 * xn - s2 * yn), yw - (s2 * xn + c2 * yn), phi)


def _exact_column(q, key, robot: Robot):
    """One soft column of the exact J and its lever (e_i . d p_wi / d s)."""
    still, wheel, direction = _EXACT_CASES[key]
    g = robot.geometry
    s = ca.SX.sym("s")
    k1 = q[3] + direction[0] * s
    k2 = q[4] + direction[1] * s
    if still == 0:
        pose = q[0:3]
    else:
        pose = _anchored_pose(q, still, k1 if still == 1 else k2, robot)
    p_world = to_world_sym(pose, wheel_positions_body_sym(k1, k2, g)[:, wheel - 1])
    heading = q[2] + wheel_headings_sym(q[3], q[4], g)[wheel - 1]
    dp = ca.substitute(ca.jacobian(p_world, s), s, 0.0)
    dpose = ca.substitute(ca.jacobian(pose, s), s, 0.0) if still else ca.SX(3, 1)
    lever = ca.cos(heading) * dp[0] + ca.sin(heading) * dp[1]
    thr = robot.kinematics.singular_lever_m2
    bounded = ca.if_else(lever >= 0, ca.fmax(lever, thr), ca.fmin(lever, -thr))
    rate = (1.0 if wheel == 1 else -1.0) / bounded  # wheel 1 rolls at +v1, wheel 3 at -v2
    col = ca.vertcat(dpose * rate, direction[0] * rate, direction[1] * rate)
    return col, lever


def _exact_soft(q, flags, robot: Robot):
    cols = [ca.SX(5, 1), ca.SX(5, 1)]
    levers = []
    for key in LEVERS:
        col, lever = _exact_column(q, key, robot)
        mode, idx = key
        cols[idx] = cols[idx] + flags[mode] * col
        levers.append(lever)
    return ca.horzcat(*cols), ca.vertcat(*levers)


def _paper_soft(q, flags, robot: Robot):
    k1, k2 = q[3], q[4]
    f01, f10, f11 = flags[(0, 1)], flags[(1, 0)], flags[(1, 1)]

    def kk(kappa, k):
        return curvature_rate_sym(kappa, k, robot)

    def ph(kappa, k):
        return heading_rate_sym(kappa, k, robot)

    d_f1 = body_position_derivative_sym(q, 1, robot)
    d_f2 = body_position_derivative_sym(q, 2, robot)
    pos1 = (f01 * kk(k2, 2) + f11 * kk(k2, 3)) * d_f2
    pos2 = (f10 * kk(k1, 2) + f11 * kk(k1, 3)) * d_f1
    col1 = ca.vertcat(
        pos1,
        -f01 * ph(k2, 2) - f11 * ph(k2, 3),
        f10 * kk(k1, 1) + f11 * kk(k1, 3),
        f01 * kk(k2, 2) + f11 * kk(k2, 3),
    )
    col2 = ca.vertcat(
        pos2,
        f10 * ph(k1, 2) + f11 * ph(k1, 3),
        f10 * kk(k1, 2) + f11 * kk(k1, 3),
        f01 * kk(k2, 1) + f11 * kk(k2, 3),
    )
    return ca.horzcat(col1, col2)


def jacobian_sym(q, sigma, robot: Robot, model: str = "exact"):
    """J(q, sigma) as a 5 x 5 CasADi SX expression (q and sigma SX)."""
    flags = _mode_flags(sigma)
    if check_model(model) == "exact":
        soft, _ = _exact_soft(q, flags, robot)
    else:
        soft = _paper_soft(q, flags, robot)
    return ca.horzcat(soft, _rigid_block(q, flags))


def rk4_step(f: Callable[[Any], Any], x: Any, h: Any) -> Any:
    """One classical Runge-Kutta step ``x + h / 6 (k1 + 2 k2 + 2 k3 + k4)`` of ``x' = f(x)``.

    The one RK4 of the package: the kinematics' step, the motion NLP and the minimum-time drive
    all build theirs with it. ``x`` and ``h`` may be numbers, numpy arrays or CasADi
    expressions (``h`` symbolic too, as in the free-end-time drive); ``f`` holds everything
    else (the mode, the input) fixed.
    """
    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


class Kinematics:
    """CasADi Functions of one robot's kinematics in one model variant, built once.

    Use :func:`get_kinematics` to share one instance per (robot, model).

    Attributes
    ----------
    J : casadi.Function
        ``J(q, sigma) -> 5 x 5``.
    qdot : casadi.Function
        ``qdot(q, sigma, v) -> 5 x 1``.
    step : casadi.Function
        One RK4 step ``step(q, sigma, v, dt) -> q_next`` with sigma and v held.
    levers : casadi.Function
        ``levers(q) -> 6 x 1``, the exact model's bend levers (m^2) in the order of
        :data:`LEVERS` (``None`` for the paper model, which has no singularity).
    """

    def __init__(self, robot: Robot, model: str = "exact") -> None:
        self.robot = robot
        self.model = check_model(model)
        q = ca.SX.sym("q", 5)
        sigma = ca.SX.sym("sigma", 2)
        v = ca.SX.sym("v", 5)
        dt = ca.SX.sym("dt")
        jac = ca.cse(jacobian_sym(q, sigma, robot, model))  # shared subexpressions: ~3x faster
        self.J = ca.Function("J", [q, sigma], [jac], ["q", "sigma"], ["J"])
        self.qdot = ca.Function("qdot", [q, sigma, v], [ca.mtimes(jac, v)])
        q_next = rk4_step(lambda x: self.qdot(x, sigma, v), q, dt)
        self.step = ca.Function("rk4", [q, sigma, v, dt], [q_next], ["q", "sigma", "v", "dt"],
                                ["q_next"])
        if model == "exact":
            _, levers = _exact_soft(q, _mode_flags(sigma), robot)
            self.levers: ca.Function | None = ca.Function("levers", [q], [levers])
        else:
            self.levers = None
        self._maps: dict[int, ca.Function] = {}
        self._sigma_dm = {mode: ca.DM(mode) for mode in MODES}  # saves a conversion per call

    def jacobian(self, q: np.ndarray, sigma: tuple[int, int]) -> np.ndarray:
        """Numeric J for an already validated q and sigma."""
        return self.J(q, self._sigma_dm[sigma]).full()

    def step_to_limit(self, q: np.ndarray, sigma: tuple[int, int], v: np.ndarray, h: float,
                      limit: float) -> tuple[np.ndarray, float, bool]:
        """One RK4 step of length h, shortened to land on the curvature limit if it would cross it.

        Returns ``(q_next, h_used, hit)``. The landing step is found by the secant method on the
        step length, so that pose and curvatures stay consistent (no clipping of kappa alone);
        q must be within the limit.
        """
        q_next = self.step(q, sigma, v, h).full().ravel()
        excess = float(np.max(np.abs(q_next[3:]))) - limit
        if excess <= 0.0:
            return q_next, h, False
        lo, g_lo = 0.0, float(np.max(np.abs(q[3:]))) - limit  # g_lo <= 0
        hi, g_hi = h, excess
        for _ in range(30):
            mid = hi - g_hi * (hi - lo) / (g_hi - g_lo) if g_hi != g_lo else 0.5 * (lo + hi)
            if not lo < mid < hi:
                mid = 0.5 * (lo + hi)
            q_mid = self.step(q, sigma, v, mid).full().ravel()
            g_mid = float(np.max(np.abs(q_mid[3:]))) - limit
            if g_mid > 0.0:
                hi, g_hi = mid, g_mid
            else:
                lo, g_lo = mid, g_mid
            if -g_lo < 1e-9 * limit:
                break
        return self.step(q, sigma, v, lo).full().ravel(), lo, True

    def jacobian_batch(self, qs: np.ndarray, sigmas: np.ndarray) -> np.ndarray:
        """J at n configurations in one call of a mapped Function: (n, 5), (n, 2) -> (n, 5, 5)."""
        n = qs.shape[0]
        fn = self._maps.get(n)
        if fn is None:
            fn = self.J.map(n)
            if len(self._maps) > 8:
                self._maps.clear()
            self._maps[n] = fn
        out = np.asarray(fn(qs.T, sigmas.T))  # 5 x 5n, blocks side by side
        return out.reshape(5, n, 5).transpose(1, 0, 2)


@functools.lru_cache(maxsize=16)
def get_kinematics(robot: Robot, model: str = "exact") -> Kinematics:
    """The shared :class:`Kinematics` of a robot and model (built on first use)."""
    return Kinematics(robot, check_model(model))


def jacobian(q: object, sigma: object, robot: Robot, model: str = "exact") -> np.ndarray:
    """The hybrid Jacobian J(q, sigma), shape (5, 5): ``q_dot = J @ v``.

    Parameters
    ----------
    q : array_like, shape (5,)
        ``[x, y, phi, kappa1, kappa2]``.
    sigma : array_like, shape (2,)
        Stiffness of VSS1 and VSS2, each 0 (rigid) or 1 (soft).
    robot : Robot
    model : {"exact", "paper"}
    """
    kin = get_kinematics(robot, check_model(model))
    return kin.jacobian(as_q(q), as_sigma(sigma))


def jacobian_batch(qs: object, sigma: object, robot: Robot, model: str = "exact") -> np.ndarray:
    """J at many configurations in one call (CasADi ``map``).

    Parameters
    ----------
    qs : array_like, shape (n, 5)
    sigma : array_like, shape (2,) or (n, 2)
        One stiffness for all, or one per configuration.
    robot : Robot
        The robot whose geometry sets J.
    model : {"exact", "paper"}
        The kinematic model.

    Returns
    -------
    ndarray, shape (n, 5, 5)
    """
    arr = np.asarray(qs, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 5 or arr.shape[0] == 0:
        raise InputError(f"qs must have shape (n, 5), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError("qs must be finite")
    sig = np.asarray(sigma, dtype=float)
    if sig.shape == (2,):
        sig = np.tile(sig, (arr.shape[0], 1))
    if sig.shape != (arr.shape[0], 2) or not np.all((sig == 0.0) | (sig == 1.0)):
        raise InputError("sigma must be (2,) or (n, 2) values of 0 or 1")
    return get_kinematics(robot, check_model(model)).jacobian_batch(arr, sig)


def bend_levers(q: object, robot: Robot) -> np.ndarray:
    """The exact model's bend levers (m^2) at q, in the order of :data:`LEVERS`, shape (6,)."""
    lev = get_kinematics(robot, "exact").levers
    assert lev is not None
    return np.asarray(lev(as_q(q))).ravel()


@dataclass(frozen=True)
class Trajectory:
    """Forward-kinematics result.

    Attributes
    ----------
    t : ndarray, shape (n,)
    q : ndarray, shape (n, 5)
    status : str
        ``"completed"``, ``"curvature_limit"`` (stopped on the limit of the mode) or
        ``"singular"`` (the driven wheel's lever fell below ``singular_lever_m2``).
    """

    t: np.ndarray
    q: np.ndarray
    status: str


def _active_levers(sigma: tuple[int, int], v: np.ndarray) -> list[int]:
    return [i for i, (mode, idx) in enumerate(LEVERS) if mode == sigma and v[idx] != 0.0]


def integrate(
    q0: object,
    sigma: object,
    v: object,
    duration_s: float,
    robot: Robot,
    model: str = "exact",
    dt_s: float = 0.01,
) -> Trajectory:
    """Integrate q_dot = J(q, sigma) v with RK4 at constant sigma and v.

    Stops early on the curvature limit of the mode (the last step is shortened to land on it)
    or, in the exact model, at a kinematic singularity of the driven wheel. At most
    :data:`MAX_INTEGRATION_STEPS` steps (``duration_s / dt_s``).
    """
    q = as_q(q0, robot.geometry, "q0")
    sig = as_sigma(sigma)
    va = as_v(v)
    duration_s = require_number(duration_s, "duration", strict=False)
    dt_s = require_number(dt_s, "dt")
    if duration_s / dt_s > MAX_INTEGRATION_STEPS:
        raise InputError(f"duration / dt = {duration_s / dt_s:.3g} steps is more than the "
                         f"{MAX_INTEGRATION_STEPS} an integration may take")
    kin = get_kinematics(robot, check_model(model))
    limit = curvature_limit(sig, robot.geometry)
    levers = kin.levers
    active = _active_levers(sig, va) if levers is not None else []
    thr = robot.kinematics.singular_lever_m2
    ts, qs = [0.0], [q.copy()]
    t, status = 0.0, "completed"
    moves_kappa = sig != (0, 0) and (va[0] != 0.0 or va[1] != 0.0)
    if moves_kappa and np.max(np.abs(q[3:])) > limit:
        # e.g. a Case-3 bend from beyond pi / l: the mode cannot start here
        return Trajectory(np.asarray(ts), np.asarray(qs), "curvature_limit")
    while t < duration_s - 1e-12:
        if active and levers is not None:
            lev = levers(q).full().ravel()
            if np.min(np.abs(lev[active])) < thr:
                status = "singular"
                break
        h = min(dt_s, duration_s - t)
        if moves_kappa:
            q, h, hit = kin.step_to_limit(q, sig, va, h, limit)
        else:
            q, hit = kin.step(q, sig, va, h).full().ravel(), False
        t += h
        ts.append(t)
        qs.append(q.copy())
        if hit:
            status = "curvature_limit"
            break
    return Trajectory(np.asarray(ts), np.asarray(qs), status)


def simulate(
    q0: object,
    sigma: object,
    v: object,
    duration_s: float,
    robot: Robot,
    model: str = "exact",
    dt_s: float = 0.01,
) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics at constant stiffness and input.

    Returns
    -------
    t : ndarray, shape (n,)
    q : ndarray, shape (n, 5)
        Ends early on a curvature limit or a singularity; :func:`integrate` also says why.
    """
    traj = integrate(q0, sigma, v, duration_s, robot, model, dt_s)
    return traj.t, traj.q
