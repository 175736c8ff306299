"""Independent plain-numpy reference of the 2SR geometry and kinematics, for tests and benchmarks.

This module is deliberately written without CasADi and without the package's CasADi code
(:mod:`twosr_mpc.model.geometry`, :mod:`twosr_mpc.model.wheels`, :mod:`twosr_mpc.model.spiral`,
:mod:`twosr_mpc.model.kinematics`): it re-derives everything from the formulas of docs/design.md
§2-3 so that the tests can compare two implementations that share nothing but the robot
parameters, and so that the benchmarks have a plain-numpy baseline to time CasADi against.

What is here:

* :func:`end_frames` -- segment end frames {b1}, {b2} (eq. 7), safe at kappa = 0 (``np.sinc``);
* :func:`wheel_positions`, :func:`wheel_headings` -- eqs. 5-6 and psi (body frame, no phi);
* :func:`configuration_matrix` -- V(q, sigma) (eqs. 1-4);
* :func:`bend_levers` -- the exact model's six levers ``e_i . d p_wi / d kappa`` (m^2);
* :func:`jacobian` -- J(q, sigma) for the ``exact`` and the ``paper`` model.

Derivatives by curvature are computed either analytically (``derivative="analytic"``, the
default: closed-form derivatives of the segment formulas, with Taylor series near kappa = 0) or
by central finite differences of this module's own closed-form numpy geometry
(``derivative="fd"``). The two are independent of each other as well, so the tests can check
the analytic formulas against finite differences too.

Conventions (docs/design.md §2): ``q = [x, y, phi, kappa1, kappa2]``, ``sigma = (s1, s2)`` with 0
rigid and 1 soft, ``v = [v1, v2, u0, v0, r0]``; wheel i (1-4) sits on segment 1, 1, 2, 2.
"""

from __future__ import annotations

import math

import numpy as np

from twosr_mpc.config.params import Robot

__all__ = [
    "MODELS",
    "DERIVATIVES",
    "LEVER_CASES",
    "WHEEL_BETA",
    "WHEEL_SEGMENT",
    "DEFAULT_FD_STEP_EXACT_PER_M",
    "DEFAULT_FD_STEP_PAPER_PER_M",
    "end_frames",
    "wheel_positions",
    "wheel_headings",
    "configuration_matrix",
    "bend_levers",
    "spiral_radius",
    "spiral_curvature_rate",
    "spiral_heading_rate",
    "spiral_body_point",
    "spiral_body_point_derivative",
    "body_position_derivative",
    "jacobian",
]

MODELS = ("exact", "paper")
DERIVATIVES = ("analytic", "fd")

#: beta_i of wheels 1-4 relative to their end frame (paper §III-A).
WHEEL_BETA = (math.pi / 2.0, 0.0, -math.pi / 2.0, math.pi)
#: The segment (1 or 2) whose end frame carries wheel i.
WHEEL_SEGMENT = (1, 1, 2, 2)

_Case = tuple[int, int, tuple[float, float]]

#: The six soft-state cases of the exact model, keyed by (mode, input index), in the same order as
#: ``twosr_mpc.model.kinematics.LEVERS``: (still part: 0 body / 1 LU1 / 2 LU2, driven wheel (1 or
#: 3), #: curvature direction (d kappa1 / d s, d kappa2 / d s)).
LEVER_CASES: tuple[tuple[tuple[tuple[int, int], int], _Case], ...] = (
    (((1, 0), 0), (0, 1, (1.0, 0.0))),  # Case 1: VSS1 soft, LU1 drives, body still
    (((1, 0), 1), (1, 3, (1.0, 0.0))),  # Case 2: VSS1 soft, LU2 drives, LU1 still
    (((0, 1), 0), (2, 1, (0.0, 1.0))),  # Case 2: VSS2 soft, LU1 drives, LU2 still
    (((0, 1), 1), (0, 3, (0.0, 1.0))),  # Case 1: VSS2 soft, LU2 drives, body still
    (((1, 1), 0), (2, 1, (1.0, 1.0))),  # Case 3: both soft, LU1 drives, LU2 still
    (((1, 1), 1), (1, 3, (1.0, 1.0))),  # Case 3: both soft, LU2 drives, LU1 still
)

#: Default central-difference step in curvature (1/m) for ``derivative="fd"``, exact model. The
#: geometry is analytic in kappa with derivatives of order l^n times a lever arm (~0.1 m), so the
#: truncation error at 1e-4 1/m (a bend-angle step of 4e-6 rad) is ~1e-15 and round-off dominates.
DEFAULT_FD_STEP_EXACT_PER_M = 1.0e-4
#: Default step for the paper model: its smoothed |kappa l| bends sharply within
#: ``abs_smoothing_rad`` (1e-3 rad) of kappa = 0, so the step must be much smaller than
#: eps / l = 0.025 1/m for the truncation error to stay small there.
DEFAULT_FD_STEP_PAPER_PER_M = 1.0e-5

_SERIES_SWITCH = 0.25  # below |alpha| = 0.25 rad the derivatives use their Taylor series


# ---------------------------------------------------------------------------------------------
# input checks (plain ValueError: this module does not depend on the package's validation)


def _q(q: object) -> np.ndarray:
    arr = np.asarray(q, dtype=float)
    if arr.shape != (5,):
        raise ValueError(f"q must be 5 numbers, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"q must be finite, got {arr.tolist()}")
    return arr


def _sigma(sigma: object) -> tuple[int, int]:
    arr = np.asarray(sigma, dtype=float)
    if arr.shape != (2,) or not np.all((arr == 0.0) | (arr == 1.0)):
        raise ValueError(f"sigma must be two values of 0 or 1, got {sigma!r}")
    return (int(arr[0]), int(arr[1]))


def _frame(frame: str) -> str:
    if frame not in ("world", "body"):
        raise ValueError(f"frame must be 'world' or 'body', got {frame!r}")
    return frame


# ---------------------------------------------------------------------------------------------
# scalar building blocks


def _sinc(alpha: float) -> float:
    """sin(alpha) / alpha, exact at 0 (numpy's sinc is sin(pi x) / (pi x))."""
    return float(np.sinc(alpha / math.pi))


def _along_across(kappa: float, l_seg: float) -> tuple[float, float]:
    """(sin(alpha) / kappa, (1 - cos(alpha)) / kappa) with alpha = kappa l, never dividing by kappa.

    Uses sin(a)/k = l sinc(a) and (1 - cos a)/k = l a sinc(a/2)^2 / 2 (docs/design.md §2).
    """
    alpha = kappa * l_seg
    return l_seg * _sinc(alpha), l_seg * alpha * _sinc(alpha / 2.0) ** 2 / 2.0


def _d_sinc(alpha: float) -> float:
    """d/d alpha of sin(alpha)/alpha: (alpha cos alpha - sin alpha) / alpha^2.

    Taylor series ``sum_{n>=1} (-1)^n 2n alpha^(2n-1) / (2n+1)!`` (6 terms) below
    ``|alpha| < 0.25``, where the closed form would lose digits to cancellation.
    """
    if abs(alpha) < _SERIES_SWITCH:
        return sum(
            (-1.0) ** n * 2.0 * n * alpha ** (2 * n - 1) / math.factorial(2 * n + 1)
            for n in range(1, 7)
        )
    return (alpha * math.cos(alpha) - math.sin(alpha)) / alpha**2


def _d_versine_over(alpha: float) -> float:
    """d/d alpha of (1 - cos alpha)/alpha: (alpha sin alpha - (1 - cos alpha)) / alpha^2.

    Taylor series ``sum_{n>=1} (-1)^(n+1) (2n-1) alpha^(2n-2) / (2n)!`` (7 terms) below
    ``|alpha| < 0.25``.
    """
    if abs(alpha) < _SERIES_SWITCH:
        return sum(
            (-1.0) ** (n + 1) * (2.0 * n - 1.0) * alpha ** (2 * n - 2) / math.factorial(2 * n)
            for n in range(1, 8)
        )
    return (alpha * math.sin(alpha) - 2.0 * math.sin(alpha / 2.0) ** 2) / alpha**2


def _transform(x: float, y: float, theta: float) -> np.ndarray:
    """Homogeneous 3 x 3 matrix of the planar pose (x, y, theta)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def _rot(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def _segment_frame(kappa: float, j: int, robot: Robot) -> tuple[float, float, float]:
    """Pose (x, y, theta) of end frame {bj} in {b0} (eq. 7)."""
    g = robot.geometry
    along, across = _along_across(kappa, g.segment_length_m)
    sign = -1.0 if j == 1 else 1.0
    return sign * (g.middle_link_m / 2.0 + along), across, sign * kappa * g.segment_length_m


def _segment_frame_derivative(kappa: float, j: int, robot: Robot) -> tuple[float, float, float]:
    """d(x, y, theta) / d kappa of {bj} in {b0}, analytically (l^2 sinc', l^2 g', +-l)."""
    l_seg = robot.geometry.segment_length_m
    alpha = kappa * l_seg
    sign = -1.0 if j == 1 else 1.0
    return sign * l_seg**2 * _d_sinc(alpha), l_seg**2 * _d_versine_over(alpha), sign * l_seg


def _segment_transform_derivative(kappa: float, j: int, robot: Robot) -> np.ndarray:
    """d T_b0_bj / d kappa_j (3 x 3, last row zero)."""
    x, y, th = _segment_frame(kappa, j, robot)
    dx, dy, dth = _segment_frame_derivative(kappa, j, robot)
    c, s = math.cos(th), math.sin(th)
    return np.array([[-s * dth, -c * dth, dx], [c * dth, -s * dth, dy], [0.0, 0.0, 0.0]])


def _wheel_local(robot: Robot) -> np.ndarray:
    """Wheel positions in their own end frame (eq. 5), shape (4, 2)."""
    g = robot.geometry
    h1 = g.end_link_m + g.block_side_m + g.wheel_thickness_m / 2.0
    h2 = g.end_link_m + g.block_side_m / 2.0
    h3 = (g.block_side_m + g.wheel_thickness_m) / 2.0
    return np.array([[-h1, 0.0], [-h2, h3], [h1, 0.0], [h2, -h3]])


def _wheel_body(kappa1: float, kappa2: float, robot: Robot) -> np.ndarray:
    """Wheel positions in {b0} (eq. 6), shape (4, 2)."""
    local = _wheel_local(robot)
    frames = (_segment_frame(kappa1, 1, robot), _segment_frame(kappa2, 2, robot))
    out = np.empty((4, 2))
    for i in range(4):
        x, y, th = frames[WHEEL_SEGMENT[i] - 1]
        out[i] = np.array([x, y]) + _rot(th) @ local[i]
    return out


# ---------------------------------------------------------------------------------------------
# public geometry


def end_frames(q: object, robot: Robot, frame: str = "body") -> np.ndarray:
    """Poses of the segment end frames {b1}, {b2} (eq. 7).

    Parameters
    ----------
    q : array_like, shape (5,)
        ``[x, y, phi, kappa1, kappa2]``.
    robot : Robot
    frame : {"body", "world"}
        Poses in {b0} (default) or in the world.

    Returns
    -------
    ndarray, shape (2, 3)
        Row j-1 is (x, y, theta) of {bj}; in {b0}, theta1 = -alpha1 and theta2 = +alpha2.
    """
    qa = _q(q)
    out = np.array([_segment_frame(qa[3], 1, robot), _segment_frame(qa[4], 2, robot)])
    if _frame(frame) == "world":
        xy = out[:, :2] @ _rot(qa[2]).T + qa[:2]
        out = np.column_stack([xy, out[:, 2] + qa[2]])
    return out


def wheel_positions(q: object, robot: Robot, frame: str = "world") -> np.ndarray:
    """Positions of wheels 1-4 (eqs. 5-6).

    Parameters
    ----------
    q : array_like, shape (5,)
    robot : Robot
    frame : {"world", "body"}

    Returns
    -------
    ndarray, shape (4, 2)
        Row i is wheel i+1's (x, y) in metres.
    """
    qa = _q(q)
    body = _wheel_body(qa[3], qa[4], robot)
    if _frame(frame) == "body":
        return body
    return body @ _rot(qa[2]).T + qa[:2]


def wheel_headings(q: object, robot: Robot) -> np.ndarray:
    """Body-frame wheel headings ``psi_i = (-1)^j alpha_j + beta_i`` (eq. 8 without phi).

    Parameters
    ----------
    q : array_like, shape (5,)
    robot : Robot

    Returns
    -------
    ndarray, shape (4,)
        psi of wheels 1-4 in rad. phi is not included (docs/design.md §2): add ``q[2]`` for the
        world headings.
    """
    qa = _q(q)
    l_seg = robot.geometry.segment_length_m
    signed = (-qa[3] * l_seg, qa[4] * l_seg)
    return np.array([signed[WHEEL_SEGMENT[i] - 1] + WHEEL_BETA[i] for i in range(4)])


def configuration_matrix(q: object, sigma: object, robot: Robot) -> np.ndarray:
    """The wheels' configuration matrix V(q, sigma) of eqs. 1-4: ``omega = V @ v``.

    Soft (any segment soft): ``omega1 = v1 / rho_w``, ``omega3 = -v2 / rho_w``, others 0.
    Rigid: row i is ``[0, 0, cos psi_i, sin psi_i, x_wi sin psi_i - y_wi cos psi_i] / rho_w`` with
    body-frame positions and headings.

    Parameters
    ----------
    q : array_like, shape (5,)
    sigma : array_like, shape (2,)
    robot : Robot

    Returns
    -------
    ndarray, shape (4, 5)
    """
    qa = _q(q)
    s1, s2 = _sigma(sigma)
    rw = robot.geometry.wheel_radius_m
    out = np.zeros((4, 5))
    if s1 or s2:
        out[0, 0] = 1.0 / rw
        out[2, 1] = -1.0 / rw
        return out
    pos = wheel_positions(qa, robot, "body")
    psi = wheel_headings(qa, robot)
    c, s = np.cos(psi), np.sin(psi)
    out[:, 2] = c / rw
    out[:, 3] = s / rw
    out[:, 4] = (pos[:, 0] * s - pos[:, 1] * c) / rw
    return out


# ---------------------------------------------------------------------------------------------
# exact model


def _bent_state(q: np.ndarray, still: int, wheel: int, direction: tuple[float, float], s: float,
                robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form pose and driven-wheel world position after the curvatures move by
    ``s * direction`` with the still part (0 body, 1 LU1's frame {b1}, 2 LU2's frame {b2}) fixed
    in the world (eq. 7 inverted for the body pose)."""
    k1, k2 = q[3] + direction[0] * s, q[4] + direction[1] * s
    if still == 0:
        pose = q[:3].copy()
    else:
        j = still
        t_now = _transform(*q[:3]) @ _transform(*_segment_frame(q[2 + j], j, robot))
        t_new = t_now @ np.linalg.inv(_transform(*_segment_frame((k1, k2)[j - 1], j, robot)))
        pose = np.array([t_new[0, 2], t_new[1, 2], math.atan2(t_new[1, 0], t_new[0, 0])])
        # keep phi continuous with q's phi (atan2 wraps to (-pi, pi])
        pose[2] = q[2] + math.remainder(pose[2] - q[2], 2.0 * math.pi)
    body = _wheel_body(k1, k2, robot)[wheel - 1]
    return pose, pose[:2] + _rot(pose[2]) @ body


def _case_derivatives_analytic(q: np.ndarray, still: int, wheel: int,
                               direction: tuple[float, float],
                               robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """(d pose / d s, d p_wheel_world / d s) at s = 0, analytically.

    Body still: ``dp = R(phi) dT_bj/dkappa w``. LU k still: ``T_w_b0(s) = T_w_bk T_k(s)^-1`` so
    ``T_w_b0^-1 dT_w_b0/ds = Xi = -T_k' T_k^-1`` (a body twist), ``phi' = Xi[1, 0]``,
    ``(x', y') = R(phi) Xi[:2, 2]`` and ``dp = R(phi) (Xi p_b + dp_b/ds)``.
    """
    i = wheel - 1
    j_wheel = WHEEL_SEGMENT[i]
    local = np.append(_wheel_local(robot)[i], 1.0)
    t_seg = _transform(*_segment_frame(q[2 + j_wheel], j_wheel, robot))
    p_body = (t_seg @ local)[:2]
    dp_body = direction[j_wheel - 1] * (
        _segment_transform_derivative(q[2 + j_wheel], j_wheel, robot) @ local)[:2]
    rot = _rot(q[2])
    if still == 0:
        return np.zeros(3), rot @ dp_body
    k = still
    t_k = _transform(*_segment_frame(q[2 + k], k, robot))
    xi = -direction[k - 1] * _segment_transform_derivative(q[2 + k], k, robot) @ np.linalg.inv(t_k)
    dpose = np.concatenate([rot @ xi[:2, 2], [xi[1, 0]]])
    dp = rot @ (xi[:2, :2] @ p_body + xi[:2, 2] + dp_body)
    return dpose, dp


def _case_derivatives_fd(q: np.ndarray, still: int, wheel: int, direction: tuple[float, float],
                         robot: Robot, step: float) -> tuple[np.ndarray, np.ndarray]:
    """(d pose / d s, d p_wheel_world / d s) at s = 0 by central differences of
    :func:`_bent_state` with step ``step`` (1/m)."""
    pose_p, p_p = _bent_state(q, still, wheel, direction, step, robot)
    pose_m, p_m = _bent_state(q, still, wheel, direction, -step, robot)
    return (pose_p - pose_m) / (2.0 * step), (p_p - p_m) / (2.0 * step)


def _case_derivatives(q: np.ndarray, case: _Case, robot: Robot,
                      derivative: str, step: float | None) -> tuple[np.ndarray, np.ndarray]:
    still, wheel, direction = case
    if derivative == "analytic":
        return _case_derivatives_analytic(q, still, wheel, direction, robot)
    h = DEFAULT_FD_STEP_EXACT_PER_M if step is None else step
    return _case_derivatives_fd(q, still, wheel, direction, robot, h)


def _lever(q: np.ndarray, wheel: int, dp: np.ndarray, robot: Robot) -> float:
    heading = q[2] + wheel_headings(q, robot)[wheel - 1]
    return math.cos(heading) * dp[0] + math.sin(heading) * dp[1]


def _derivative_arg(derivative: str) -> str:
    if derivative not in DERIVATIVES:
        raise ValueError(f"derivative must be one of {DERIVATIVES}, got {derivative!r}")
    return derivative


def bend_levers(q: object, robot: Robot, derivative: str = "analytic",
                fd_step: float | None = None) -> np.ndarray:
    """The exact model's bend levers ``e_i . d p_wi / d kappa`` (m^2), in the order of
    :data:`LEVER_CASES` (the same as ``twosr_mpc.model.kinematics.LEVERS``), unbounded.

    Parameters
    ----------
    q : array_like, shape (5,)
    robot : Robot
    derivative : {"analytic", "fd"}
        Analytic derivatives of the segment formulas, or central differences of the closed-form
        geometry with step ``fd_step`` (default :data:`DEFAULT_FD_STEP_EXACT_PER_M`).
    fd_step : float, optional

    Returns
    -------
    ndarray, shape (6,)
    """
    qa = _q(q)
    d = _derivative_arg(derivative)
    out = np.empty(6)
    for n, (_, case) in enumerate(LEVER_CASES):
        _, dp = _case_derivatives(qa, case, robot, d, fd_step)
        out[n] = _lever(qa, case[1], dp, robot)
    return out


def _bounded(lever: float, thr: float) -> float:
    return max(lever, thr) if lever >= 0.0 else min(lever, -thr)


def _exact_soft(q: np.ndarray, mode: tuple[int, int], robot: Robot, derivative: str,
                step: float | None) -> np.ndarray:
    cols = np.zeros((5, 2))
    thr = robot.kinematics.singular_lever_m2
    for (case_mode, idx), case in LEVER_CASES:
        if case_mode != mode:
            continue
        dpose, dp = _case_derivatives(q, case, robot, derivative, step)
        lever = _lever(q, case[1], dp, robot)
        rate = (1.0 if case[1] == 1 else -1.0) / _bounded(lever, thr)
        cols[:3, idx] = dpose * rate
        cols[3, idx] = case[2][0] * rate
        cols[4, idx] = case[2][1] * rate
    return cols


# ---------------------------------------------------------------------------------------------
# paper model


def _abs_alpha(kappa: float, robot: Robot) -> float:
    """Smoothed |kappa l|: sqrt((kappa l)^2 + eps^2) - eps."""
    alpha = kappa * robot.geometry.segment_length_m
    eps = robot.spiral.abs_smoothing_rad
    return math.sqrt(alpha**2 + eps**2) - eps


def _d_abs_alpha(kappa: float, robot: Robot) -> float:
    """d/d kappa of the smoothed |kappa l|: l alpha / sqrt(alpha^2 + eps^2)."""
    l_seg = robot.geometry.segment_length_m
    alpha = kappa * l_seg
    eps = robot.spiral.abs_smoothing_rad
    return l_seg * alpha / math.sqrt(alpha**2 + eps**2)


def spiral_radius(kappa: float, k: int, robot: Robot) -> float:
    """Spiral radius ``rho_k(kappa) = a_k exp(-|b_k| (|kappa l| / m_k + pi))``.

    |kappa l| is smoothed as ``sqrt((kappa l)^2 + eps^2) - eps`` with
    ``eps = robot.spiral.abs_smoothing_rad``, so rho is even and smooth in kappa.

    Parameters
    ----------
    kappa : float
        Curvature in 1/m.
    k : {1, 2, 3}
        Spiral I, II or III (Table I).
    robot : Robot

    Returns
    -------
    float
        rho_k in metres.
    """
    sp = robot.spiral
    a = sp.a_over_l[k - 1] * robot.geometry.segment_length_m
    return a * math.exp(-sp.b_abs[k - 1] * (_abs_alpha(kappa, robot) / sp.m[k - 1] + math.pi))


def spiral_curvature_rate(kappa: float, k: int, robot: Robot) -> float:
    """Curvature rate per unit LU speed ``K_k(kappa) = m_k / (l rho_k(kappa))``.

    Parameters
    ----------
    kappa : float
    k : {1, 2, 3}
    robot : Robot

    Returns
    -------
    float
        K_k in 1/m^2.
    """
    rho = spiral_radius(kappa, k, robot)
    return robot.spiral.m[k - 1] / (robot.geometry.segment_length_m * rho)


def spiral_heading_rate(kappa: float, k: int, robot: Robot) -> float:
    """Heading rate per unit LU speed ``Phi_k(kappa) = m_k / rho_k(kappa) = l K_k``.

    Parameters
    ----------
    kappa : float
    k : {1, 2, 3}
    robot : Robot

    Returns
    -------
    float
        Phi_k in 1/m.
    """
    return robot.spiral.m[k - 1] / spiral_radius(kappa, k, robot)


def spiral_body_point(kappa: float, robot: Robot) -> np.ndarray:
    """The body origin F in the spiral frame {c} (eqs. 16-17).

    ``F = (l0/2) (cos a, sin a) + rho_I(kappa) (cos(a/m_I), sin(a/m_I))`` with ``a = kappa l``;
    {c} has x from the still LU towards the body and y towards positive bending.

    Parameters
    ----------
    kappa : float
    robot : Robot

    Returns
    -------
    ndarray, shape (2,)
        F in metres.
    """
    g = robot.geometry
    a = kappa * g.segment_length_m
    m1 = robot.spiral.m[0]
    rho = spiral_radius(kappa, 1, robot)
    half = g.middle_link_m / 2.0
    return np.array([half * math.cos(a) + rho * math.cos(a / m1),
                     half * math.sin(a) + rho * math.sin(a / m1)])


def spiral_body_point_derivative(kappa: float, robot: Robot, derivative: str = "analytic",
                                 fd_step: float | None = None) -> np.ndarray:
    """d F / d kappa in the spiral frame {c}, d rho / d kappa included.

    Parameters
    ----------
    kappa : float
    robot : Robot
    derivative : {"analytic", "fd"}
        Analytic: ``(l0/2) l (-sin a, cos a) + rho' (cos(a/m), sin(a/m))
        + rho (l/m) (-sin(a/m), cos(a/m))`` with ``rho' = -rho (|b|/m) d|kappa l|/d kappa``;
        or central differences of :func:`spiral_body_point` with step ``fd_step`` (default
        :data:`DEFAULT_FD_STEP_PAPER_PER_M`).
    fd_step : float, optional

    Returns
    -------
    ndarray, shape (2,)
        In m^2 (metres per 1/m).
    """
    d = _derivative_arg(derivative)
    if d == "fd":
        h = DEFAULT_FD_STEP_PAPER_PER_M if fd_step is None else fd_step
        return (spiral_body_point(kappa + h, robot) - spiral_body_point(kappa - h, robot)) / (2 * h)
    g, sp = robot.geometry, robot.spiral
    l_seg = g.segment_length_m
    a = kappa * l_seg
    m1, b1 = sp.m[0], sp.b_abs[0]
    rho = spiral_radius(kappa, 1, robot)
    d_rho = -rho * b1 / m1 * _d_abs_alpha(kappa, robot)
    half = g.middle_link_m / 2.0
    cm, sm = math.cos(a / m1), math.sin(a / m1)
    return np.array([
        -half * l_seg * math.sin(a) + d_rho * cm - rho * l_seg / m1 * sm,
        half * l_seg * math.cos(a) + d_rho * sm + rho * l_seg / m1 * cm,
    ])


def body_position_derivative(q: object, j: int, robot: Robot, derivative: str = "analytic",
                             fd_step: float | None = None) -> np.ndarray:
    """d F_j / d kappa_j in the world: the paper model's body-position motion per unit curvature.

    :func:`spiral_body_point_derivative` at kappa_j, mirrored (x negated) for j = 2, then rotated
    by the world heading of {bj} (phi - alpha1 for j = 1, phi + alpha2 for j = 2).

    Parameters
    ----------
    q : array_like, shape (5,)
    j : {1, 2}
        The bending segment.
    robot : Robot
    derivative : {"analytic", "fd"}
    fd_step : float, optional

    Returns
    -------
    ndarray, shape (2,)
        In m^2 (metres per 1/m).
    """
    qa = _q(q)
    if j not in (1, 2):
        raise ValueError(f"segment must be 1 or 2, got {j!r}")
    kappa = qa[2 + j]
    d_c = spiral_body_point_derivative(kappa, robot, derivative, fd_step)
    l_seg = robot.geometry.segment_length_m
    if j == 1:
        theta, d_b = qa[2] - kappa * l_seg, d_c
    else:
        theta, d_b = qa[2] + kappa * l_seg, np.array([-d_c[0], d_c[1]])
    return _rot(theta) @ d_b


def _paper_soft(q: np.ndarray, mode: tuple[int, int], robot: Robot, derivative: str,
                step: float | None) -> np.ndarray:
    k1, k2 = q[3], q[4]
    f01, f10, f11 = float(mode == (0, 1)), float(mode == (1, 0)), float(mode == (1, 1))
    if not (f01 or f10 or f11):
        return np.zeros((5, 2))

    def kk(kappa: float, k: int) -> float:
        return spiral_curvature_rate(kappa, k, robot)

    def ph(kappa: float, k: int) -> float:
        return spiral_heading_rate(kappa, k, robot)

    cols = np.zeros((5, 2))
    # eq. 18 as docs/design.md §3 writes it, row by row
    cols[3] = (f10 * kk(k1, 1) + f11 * kk(k1, 3), f10 * kk(k1, 2) + f11 * kk(k1, 3))
    cols[4] = (f01 * kk(k2, 2) + f11 * kk(k2, 3), f01 * kk(k2, 1) + f11 * kk(k2, 3))
    cols[2] = (-f01 * ph(k2, 2) - f11 * ph(k2, 3), f10 * ph(k1, 2) + f11 * ph(k1, 3))
    c1 = f01 * kk(k2, 2) + f11 * kk(k2, 3)
    c2 = f10 * kk(k1, 2) + f11 * kk(k1, 3)
    if c1 != 0.0:
        cols[:2, 0] = c1 * body_position_derivative(q, 2, robot, derivative, step)
    if c2 != 0.0:
        cols[:2, 1] = c2 * body_position_derivative(q, 1, robot, derivative, step)
    return cols


# ---------------------------------------------------------------------------------------------
# the hybrid Jacobian


def jacobian(q: object, sigma: object, robot: Robot, model: str = "exact", *,
             derivative: str = "analytic", fd_step: float | None = None) -> np.ndarray:
    """The hybrid Jacobian J(q, sigma), shape (5, 5): ``q_dot = J @ v`` (eq. 13).

    ``J = [J^s | J^r]`` with ``J^r = not(s1 or s2) [R(phi) 0; 0 1; 0 0]``.

    ``exact``: per soft case, ``kappa_dot = +-v / lever`` (+v1 for wheel 1, -v2 for wheel 3),
    ``lever = e_i . d p_wi / d kappa`` bounded in magnitude from below by
    ``robot.kinematics.singular_lever_m2`` with its sign kept; body still (Case 1), the still LU's
    end frame fixed in the world (Case 2), or both curvatures at the same rate with the other LU
    still (Case 3). ``paper``: docs/design.md §3's corrected eq. 18 with the log-spiral fits.

    Parameters
    ----------
    q : array_like, shape (5,)
    sigma : array_like, shape (2,)
    robot : Robot
    model : {"exact", "paper"}
    derivative : {"analytic", "fd"}, keyword-only
        How the curvature derivatives (d p / d kappa, d pose / d kappa, d F / d kappa) are
        taken: closed-form derivatives, or central finite differences of this module's own
        closed-form geometry.
    fd_step : float, optional, keyword-only
        The finite-difference step in 1/m (defaults :data:`DEFAULT_FD_STEP_EXACT_PER_M`,
        :data:`DEFAULT_FD_STEP_PAPER_PER_M`).

    Returns
    -------
    ndarray, shape (5, 5)
        Columns ``v = [v1, v2, u0, v0, r0]``, rows ``q = [x, y, phi, kappa1, kappa2]``.
    """
    qa = _q(q)
    mode = _sigma(sigma)
    if model not in MODELS:
        raise ValueError(f"unknown model {model!r}: choose one of {MODELS}")
    d = _derivative_arg(derivative)
    out = np.zeros((5, 5))
    if mode == (0, 0):
        out[:2, 2:4] = _rot(qa[2])
        out[2, 4] = 1.0
        return out
    if model == "exact":
        out[:, :2] = _exact_soft(qa, mode, robot, d, fd_step)
    else:
        out[:, :2] = _paper_soft(qa, mode, robot, d, fd_step)
    return out
