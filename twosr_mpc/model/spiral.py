"""The paper's log-spiral soft-state kinematics (§III-C/D, Table I), with its typos corrected.

For spiral k (I: one segment soft, its own LU drives; II: one soft, the far LU drives; III: both
soft), ``rho_k(kappa) = a_k exp(-|b_k| (|kappa l| / m_k + pi))`` (even and continuous in kappa),
``K_k = m_k / (l rho_k)`` the curvature rate per unit LU speed and ``Phi_k = m_k / rho_k = l K_k``
the heading rate. The body position follows eq. 16: the junction G of the bending segment and the
middle link lies on spiral I about a centre fixed to the still LU, and F (the body origin) sits
l0/2 further along the middle link. Its derivative by kappa is taken at the current pose as the
anchor, with d rho / d kappa included.

|kappa l| is smoothed as ``sqrt((kappa l)^2 + eps^2) - eps`` (``spiral.abs_smoothing_rad`` in the
robot file): the mirrored fits for kappa < 0 and kappa > 0 meet at kappa = 0 with a kink in
d rho / d kappa, which would make the body-position rows of J jump there.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import casadi as ca

from twosr_mpc.config.params import Robot

__all__ = ["rho_sym", "spiral_radius_m", "curvature_rate_sym", "heading_rate_sym",
           "body_position_derivative_sym"]


def _abs_alpha(kappa, robot: Robot):
    alpha = kappa * robot.geometry.segment_length_m
    eps = robot.spiral.abs_smoothing_rad
    return ca.sqrt(alpha**2 + eps**2) - eps


def _radius(abs_alpha: Any, k: int, robot: Robot, exp: Callable[[Any], Any]) -> Any:
    """rho_k = a_k exp(-|b_k| (|alpha| / m_k + pi)) for a bend angle's magnitude |alpha|."""
    sp, l_seg = robot.spiral, robot.geometry.segment_length_m
    a = sp.a_over_l[k - 1] * l_seg
    b, m = sp.b_abs[k - 1], sp.m[k - 1]
    return a * exp(-b * (abs_alpha / m + math.pi))


def rho_sym(kappa, k: int, robot: Robot):
    """Spiral radius rho_k(kappa) in metres, k = 1, 2, 3 for spirals I, II, III."""
    return _radius(_abs_alpha(kappa, robot), k, robot, ca.exp)


def spiral_radius_m(abs_alpha_rad: float, k: int, robot: Robot) -> float:
    """Spiral radius rho_k (m) at a bend angle's magnitude ``|kappa l|``, unsmoothed, as a float.

    Parameters
    ----------
    abs_alpha_rad : float
        ``|kappa l|`` (rad), >= 0.
    k : {1, 2, 3}
        Spiral I, II or III.
    robot : Robot
        Supplies the fits (``[spiral]``) and the segment length.
    """
    return float(_radius(abs_alpha_rad, k, robot, math.exp))


def curvature_rate_sym(kappa, k: int, robot: Robot):
    """K_k(kappa) = m_k / (l rho_k(kappa)), in 1/m^2 (curvature rate per LU speed)."""
    return robot.spiral.m[k - 1] / (robot.geometry.segment_length_m * rho_sym(kappa, k, robot))


def heading_rate_sym(kappa, k: int, robot: Robot):
    """Phi_k(kappa) = m_k / rho_k(kappa) = l K_k, in 1/m (heading rate per LU speed)."""
    return robot.spiral.m[k - 1] / rho_sym(kappa, k, robot)


def body_position_derivative_sym(q, j: int, robot: Robot):
    """d F / d kappa_j in the world (2 x 1): the body origin's motion per unit curvature of
    segment j while the LU beyond it stays still (eqs. 16-17).

    In the spiral frame {c} (x from the still LU towards the body, y towards positive bending),
    ``F = (l0/2) (cos a, sin a) + rho_I(kappa) (cos(a/m_I), sin(a/m_I))`` with ``a = kappa l``.
    {c} is aligned with {b1} for segment 1 and mirrored (x reversed) from {b2} for segment 2.
    """
    g = robot.geometry
    l_seg, l0 = g.segment_length_m, g.middle_link_m
    kap = ca.SX.sym("kappa_j")
    alpha = kap * l_seg
    m1 = robot.spiral.m[0]
    rho = rho_sym(kap, 1, robot)
    f_c = ca.vertcat(
        l0 / 2.0 * ca.cos(alpha) + rho * ca.cos(alpha / m1),
        l0 / 2.0 * ca.sin(alpha) + rho * ca.sin(alpha / m1),
    )
    df = ca.Function("dF", [kap], [ca.jacobian(f_c, kap)])
    kappa_j = q[2 + j]
    d_c = df(kappa_j)
    if j == 1:
        theta = q[2] - kappa_j * l_seg  # heading of {b1} in the world
        d_b = d_c
    else:
        theta = q[2] + kappa_j * l_seg  # heading of {b2} in the world
        d_b = ca.vertcat(-d_c[0], d_c[1])
    c, s = ca.cos(theta), ca.sin(theta)
    return ca.vertcat(c * d_b[0] - s * d_b[1], s * d_b[0] + c * d_b[1])
