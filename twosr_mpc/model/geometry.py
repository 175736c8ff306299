"""Geometry of the 2SR agent: segment end frames, wheel positions and headings (eqs. 5-8).

Two layers:

* symbolic builders (``*_sym``) that take CasADi expressions and return CasADi expressions; the
  kinematics and the planners compose them;
* numeric functions (``wheel_positions``, ``wheel_headings``, ``end_frames``, ...) that evaluate
  CasADi Functions built once per robot and cached.

Conventions (docs/design.md §2): the body frame {b0} sits at the middle of the middle link, its
x axis from the LU1 side to the LU2 side; positive curvatures curl both ends towards +y. The segment
formulas use ``sin(a)/k = l sinc(a)`` and ``(1 - cos a)/k = l a sinc(a/2)^2 / 2`` so that nothing
is divided by a curvature.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from twosr_mpc.config.params import Geometry, Robot
from twosr_mpc.model.modes import as_q

__all__ = ["sinc", "end_frames_sym", "wheel_points_local", "wheel_positions_body_sym",
           "wheel_headings_sym", "to_world_sym", "WHEEL_BETA", "WHEEL_SEGMENT", "wheel_positions",
           "wheel_headings", "wheel_position_jacobian", "end_frames", "robot_outline"]

#: Wheel angles beta_i relative to their end frame (paper §III-A), wheels 1-4.
WHEEL_BETA = (math.pi / 2.0, 0.0, -math.pi / 2.0, math.pi)
#: The segment (1 or 2) whose end frame carries each wheel.
WHEEL_SEGMENT = (1, 1, 2, 2)

_SINC_SWITCH = 1e-3  # below |x| = 1e-3 the Taylor series of sinc is exact to double precision


def sinc(x):
    """sin(x)/x, safe at x = 0 for values and all derivatives (Taylor series near 0)."""
    small = ca.fabs(x) < _SINC_SWITCH
    safe = ca.if_else(small, 1.0, x)
    series = 1.0 - x**2 / 6.0 + x**4 / 120.0 - x**6 / 5040.0
    return ca.if_else(small, series, ca.sin(safe) / safe)


def _rot(theta):
    c, s = ca.cos(theta), ca.sin(theta)
    return ca.vertcat(ca.horzcat(c, -s), ca.horzcat(s, c))


def end_frames_sym(kappa1, kappa2, geometry: Geometry):
    """Poses of the segment end frames {b1}, {b2} in {b0} (eq. 7).

    Returns
    -------
    tuple
        ``((x1, y1, th1), (x2, y2, th2))`` as CasADi expressions; ``th1 = -alpha1``,
        ``th2 = +alpha2``.
    """
    l_seg, l0 = geometry.segment_length_m, geometry.middle_link_m
    out = []
    for j, kappa in ((1, kappa1), (2, kappa2)):
        alpha = kappa * l_seg
        along = l_seg * sinc(alpha)  # sin(alpha) / kappa
        across = l_seg * alpha * sinc(alpha / 2.0) ** 2 / 2.0  # (1 - cos(alpha)) / kappa
        sign = -1.0 if j == 1 else 1.0
        out.append((sign * (l0 / 2.0 + along), across, sign * alpha))
    return tuple(out)


def wheel_points_local(geometry: Geometry) -> np.ndarray:
    """Wheel positions in their own end frame (eq. 5), shape (4, 2): wheels 1, 2 in {b1}, 3, 4 in
    {b2}."""
    h1, h2, h3 = geometry.h1_m, geometry.h2_m, geometry.h3_m
    return np.array([[-h1, 0.0], [-h2, h3], [h1, 0.0], [h2, -h3]])


def _frame_point(frame, point):
    x, y, th = frame
    return ca.vertcat(x, y) + ca.mtimes(_rot(th), ca.DM(point))


def wheel_positions_body_sym(kappa1, kappa2, geometry: Geometry):
    """Wheel positions in {b0} (eq. 6), a 2 x 4 CasADi matrix (columns: wheels 1-4)."""
    frames = end_frames_sym(kappa1, kappa2, geometry)
    local = wheel_points_local(geometry)
    cols = [_frame_point(frames[WHEEL_SEGMENT[i] - 1], local[i]) for i in range(4)]
    return ca.horzcat(*cols)


def wheel_headings_sym(kappa1, kappa2, geometry: Geometry):
    """Body-frame wheel headings psi_i = (-1)^j alpha_j + beta_i (eq. 8 without phi), 4 x 1."""
    l_seg = geometry.segment_length_m
    alphas = (-kappa1 * l_seg, kappa2 * l_seg)  # (-1)^j alpha_j for j = 1, 2
    return ca.vertcat(*[alphas[WHEEL_SEGMENT[i] - 1] + WHEEL_BETA[i] for i in range(4)])


def to_world_sym(pose, points):
    """Map a 2 x n matrix of body-frame points into the world for the pose (x, y, phi)."""
    x, y, phi = pose[0], pose[1], pose[2]
    return ca.repmat(ca.vertcat(x, y), 1, points.shape[1]) + ca.mtimes(_rot(phi), points)


@dataclass(frozen=True)
class _GeometryFunctions:
    positions_body: ca.Function
    positions_world: ca.Function
    headings: ca.Function
    position_jacobian_body: ca.Function
    position_jacobian_world: ca.Function
    end_frames: ca.Function


@functools.lru_cache(maxsize=16)
def geometry_functions(robot: Robot) -> _GeometryFunctions:
    """CasADi Functions of the geometry, built once per robot."""
    g = robot.geometry
    q = ca.SX.sym("q", 5)
    pb = wheel_positions_body_sym(q[3], q[4], g)
    pw = to_world_sym(q[0:3], pb)
    psi = wheel_headings_sym(q[3], q[4], g)
    pb_flat = ca.reshape(pb, 8, 1)  # column-major: x1, y1, x2, y2, ...
    pw_flat = ca.reshape(pw, 8, 1)
    f1, f2 = end_frames_sym(q[3], q[4], g)
    frames = ca.vertcat(*f1, *f2)
    return _GeometryFunctions(
        positions_body=ca.Function("wheel_positions_body", [q], [pb]),
        positions_world=ca.Function("wheel_positions_world", [q], [pw]),
        headings=ca.Function("wheel_headings", [q], [psi]),
        position_jacobian_body=ca.Function("wheel_jac_body", [q], [ca.jacobian(pb_flat, q)]),
        position_jacobian_world=ca.Function("wheel_jac_world", [q], [ca.jacobian(pw_flat, q)]),
        end_frames=ca.Function("end_frames", [q], [frames]),
    )


def _frame_arg(frame: str) -> str:
    if frame not in ("world", "body"):
        raise ValueError(f"frame must be 'world' or 'body', got {frame!r}")
    return frame


def wheel_positions(q: object, robot: Robot, frame: str = "world") -> np.ndarray:
    """Positions of wheels 1-4.

    Parameters
    ----------
    q : array_like, shape (5,)
        Configuration ``[x, y, phi, kappa1, kappa2]``.
    robot : Robot
    frame : {"world", "body"}

    Returns
    -------
    ndarray, shape (4, 2)
        Row i is wheel i+1's (x, y) in metres.
    """
    qa = as_q(q)
    fn = geometry_functions(robot)
    f = fn.positions_world if _frame_arg(frame) == "world" else fn.positions_body
    return np.asarray(f(qa)).T.copy()


def wheel_headings(q: object, robot: Robot) -> np.ndarray:
    """Body-frame wheel headings psi (rad), shape (4,). Add q[2] for world headings."""
    return np.asarray(geometry_functions(robot).headings(as_q(q))).ravel()


def wheel_position_jacobian(q: object, robot: Robot, frame: str = "world") -> np.ndarray:
    """Derivatives of the wheel positions by q (automatic differentiation).

    Returns
    -------
    ndarray, shape (4, 2, 5)
        ``[i, c, k]`` = d(coordinate c of wheel i+1) / d q_k.
    """
    qa = as_q(q)
    fn = geometry_functions(robot)
    f = fn.position_jacobian_world if _frame_arg(frame) == "world" else fn.position_jacobian_body
    return np.asarray(f(qa)).reshape(4, 2, 5)


def end_frames(q: object, robot: Robot, frame: str = "body") -> np.ndarray:
    """Poses (x, y, theta) of the segment end frames {b1}, {b2}, shape (2, 3)."""
    qa = as_q(q)
    local = np.asarray(geometry_functions(robot).end_frames(qa)).reshape(2, 3)
    if _frame_arg(frame) == "body":
        return local
    c, s = math.cos(qa[2]), math.sin(qa[2])
    out = np.empty_like(local)
    out[:, 0] = qa[0] + c * local[:, 0] - s * local[:, 1]
    out[:, 1] = qa[1] + s * local[:, 0] + c * local[:, 1]
    out[:, 2] = local[:, 2] + qa[2]
    return out


def arc_body(kappa: float, j: int, geometry: Geometry, n: int) -> np.ndarray:
    """Points along segment j in {b0}, from the middle link outwards, shape (n, 2)."""
    l_seg, l0 = geometry.segment_length_m, geometry.middle_link_m
    s = np.linspace(0.0, l_seg, n)
    a = kappa * s
    along = s * np.sinc(a / np.pi)
    across = s * a * np.sinc(a / (2.0 * np.pi)) ** 2 / 2.0
    sign = -1.0 if j == 1 else 1.0
    return np.column_stack([sign * (l0 / 2.0 + along), across])


def robot_outline(q: object, robot: Robot, n_arc: int = 25) -> dict[str, np.ndarray]:
    """World-frame polylines to draw the robot at q.

    Returns
    -------
    dict
        ``segment1``, ``segment2``: (n_arc, 2) arcs; ``middle_link``, ``end_link1``,
        ``end_link2``: (2, 2) lines; ``lu1``, ``lu2``: (5, 2) closed squares of the LU blocks;
        ``wheels``: (4, 2, 2) wheel lines (centre +- radius along the heading).
    """
    qa = as_q(q)
    g = robot.geometry
    c, s = math.cos(qa[2]), math.sin(qa[2])
    rot = np.array([[c, -s], [s, c]])

    def world(points_body: np.ndarray) -> np.ndarray:
        return points_body @ rot.T + qa[:2]

    frames = end_frames(qa, robot, "body")
    out: dict[str, np.ndarray] = {
        "segment1": world(arc_body(qa[3], 1, g, n_arc)),
        "segment2": world(arc_body(qa[4], 2, g, n_arc)),
        "middle_link": world(np.array([[-g.middle_link_m / 2, 0.0], [g.middle_link_m / 2, 0.0]])),
    }
    half = g.block_side_m / 2.0
    for j in (1, 2):
        x, y, th = frames[j - 1]
        r = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        sign = -1.0 if j == 1 else 1.0
        link = np.array([[0.0, 0.0], [sign * g.end_link_m, 0.0]])
        cx = sign * (g.end_link_m + half)
        square = np.array(
            [[cx - half, -half], [cx + half, -half], [cx + half, half], [cx - half, half],
             [cx - half, -half]]
        )
        out[f"end_link{j}"] = world(link @ r.T + [x, y])
        out[f"lu{j}"] = world(square @ r.T + [x, y])
    centres = wheel_positions(qa, robot, "world")
    heads = wheel_headings(qa, robot) + qa[2]
    rw = g.wheel_radius_m
    d = np.column_stack([np.cos(heads), np.sin(heads)]) * rw
    out["wheels"] = np.stack([centres - d, centres + d], axis=1)
    return out


