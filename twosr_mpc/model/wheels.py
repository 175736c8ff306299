"""The wheels' configuration matrix V(q, sigma) (eqs. 1-4): omega = V v.

Soft rows (any segment soft): omega1 = v1 / rho_w, omega3 = -v2 / rho_w, omega2 = omega4 = 0.
Rigid rows (both segments rigid): V_i = [cos psi_i, sin psi_i, x_wi sin psi_i - y_wi cos psi_i]
/ rho_w with the body-frame wheel positions and headings of :mod:`twosr_mpc.model.geometry`.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from twosr_mpc.config.params import Geometry, Robot
from twosr_mpc.model.geometry import wheel_headings_sym, wheel_positions_body_sym
from twosr_mpc.model.modes import as_q, as_sigma

__all__ = ["configuration_matrix_sym", "configuration_matrix", "wheel_functions",
           "wheel_limit_factor"]


def configuration_matrix_sym(q, sigma, geometry: Geometry):
    """V(q, sigma) as a 4 x 5 CasADi expression; sigma may be symbolic (values in [0, 1])."""
    soft = 1.0 - (1.0 - sigma[0]) * (1.0 - sigma[1])  # s1 or s2
    rigid = 1.0 - soft
    pos = wheel_positions_body_sym(q[3], q[4], geometry)
    psi = wheel_headings_sym(q[3], q[4], geometry)
    rows = []
    for i in range(4):
        c, s = ca.cos(psi[i]), ca.sin(psi[i])
        tau = pos[0, i] * s - pos[1, i] * c
        v1 = soft if i == 0 else 0.0
        v2 = -soft if i == 2 else 0.0
        rows.append(ca.horzcat(v1, v2, rigid * c, rigid * s, rigid * tau))
    return ca.vertcat(*rows) / geometry.wheel_radius_m


@functools.lru_cache(maxsize=16)
def wheel_functions(robot: Robot) -> ca.Function:
    """The CasADi Function ``V(q, sigma) -> 4 x 5``, built once per robot."""
    q = ca.SX.sym("q", 5)
    sigma = ca.SX.sym("sigma", 2)
    return ca.Function(
        "V", [q, sigma], [configuration_matrix_sym(q, sigma, robot.geometry)], ["q", "sigma"],
        ["V"],
    )


def configuration_matrix(q: object, sigma: object, robot: Robot) -> np.ndarray:
    """The wheels' configuration matrix.

    Parameters
    ----------
    q : array_like, shape (5,)
    sigma : array_like, shape (2,)
        Stiffness, each 0 (rigid) or 1 (soft).
    robot : Robot

    Returns
    -------
    ndarray, shape (4, 5)
        ``omega = V @ v`` with ``v = [v1, v2, u0, v0, r0]``, wheel speeds in rad/s.
    """
    qa = as_q(q)
    s = as_sigma(sigma)
    return np.asarray(wheel_functions(robot)(qa, s))


def wheel_limit_factor(omega: np.ndarray, limit_rad_s: float, rtol: float = 0.0) -> float:
    """The factor that scales a command uniformly down to the wheels' speed limit.

    Parameters
    ----------
    omega : ndarray, shape (4,)
        The wheel speeds the command asks for (rad/s).
    limit_rad_s : float
        The speed limit (rad/s).
    rtol : float, optional
        A peak up to ``limit_rad_s (1 + rtol)`` counts as within the limit.

    Returns
    -------
    float
        ``limit_rad_s / peak`` when the fastest wheel's speed ``peak`` is beyond the limit, else
        1.0 (also when a speed is not a number: callers that may see one check it first).
    """
    peak = float(np.max(np.abs(omega)))
    return limit_rad_s / peak if peak > limit_rad_s * (1.0 + rtol) else 1.0
