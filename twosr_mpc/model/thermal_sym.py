"""CasADi model of one thermal segment for estimation.

The lumped model of :mod:`twosr_mpc.model.thermal` (read its docstring for the physics) written
as a discrete-time CasADi Function of ONE segment, for an extended Kalman filter:

* state ``x = [H, T_c, T_r, T_s]``: metal enthalpy (J, zero for solid metal at the solidus),
  coil, silicone rod and thermistor bead temperatures (°C);
* parameters ``theta = [T_a, p, g]``: the room temperature (°C), a heater power scale ``p``
  (the heat is ``p R_c(T_c) I^2``: a coil resistance, or a heater efficiency, off the robot
  file's) and a loss scale ``g`` (the loss to the room is ``g G_ma (T_m - T_a)``); ``p = g = 1``
  and ``T_a = ambient_c`` is the robot file's segment;
* input: the heater current ``I`` (A), which the board senses (its inner loop is a current loop),
  and the step ``dt`` (s).

Integration is FibreThermal's own substep, so fed the same current the two agree (to the
smoothing below): ``n`` equal substeps ``h = dt / n``; per substep the thermistor lag is exact
(exponential), the stiff coil node (time constant ~0.04 s) and the rod are implicit (the linear
2x2 system solved in closed form, so the step is stable for any ``h``) and the enthalpy explicit
(its time constants are 10 s and more). The current is held over the step (FibreThermal heats a
substep with the current at its end: fed that current at every step, the integrations coincide
when ``n`` matches FibreThermal's substeps, i.e. :func:`substeps_for`). Measured, fed
FibreThermal's current at the 0.02 s control period over a melt at the soft set-point and a
solidification at the rigid one (211 s): the enthalpy within 3e-4 J of FibreThermal's, the coil
within 0.003 K and the bead within 0.0003 K (tests/test_thermal_estimator.py asserts 0.005 J,
0.02 K, 0.005 K); the remainder is the smoothing. At coarser steps the current's variation
inside a step adds to it (0.06 J, 0.15 K at 0.1 s steps fed the end-of-step current).

Smoothing. The metal temperature is piecewise linear in the enthalpy, with kinks at the solidus
(``H = 0``) and the liquidus (``H = H_liq``)::

    T_m(H) = T_sol + s_m H + (s_s - s_m) (max(H - H_liq, 0) - max(-H, 0)),
    s_s = 1 / C_m (sensible),  s_m = (T_liq - T_sol) / H_liq (mushy),

and the model replaces each ramp ``max(u, 0)`` by its expectation under a Gaussian of standard
deviation ``w = sqrt(w0^2 + spread^2)``: ``u Phi(u / w) + w phi(u / w)``, whose slope is
``Phi(u / w)``. ``w0`` is :data:`SMOOTHING_K` kelvin of sensible heating, ``w0 = SMOOTHING_K *
C_m`` joules (0.048 J on the prototype, where ``H_liq`` is 151 J); ``spread`` (J) is an input:
0 for the plain model, the enthalpy's standard deviation for a filter, which then propagates
``E[T_m(H)]`` and its slope ``E[T_m'(H)]`` (a statistical linearisation of the kinks: a filter
whose mean sits just past a kink with a wide uncertainty does not take the far side's slope for
the truth). With no spread the smooth map is exact far from the kinks and off by at most
``(s_s - s_m) w0 / sqrt(2 pi) = (1 - s_m / s_s) SMOOTHING_K / sqrt(2 pi)`` at a kink (0.0079 K on
the prototype, a quarter of an ADC count; :func:`smoothing_error_c`), below the exact map at the
solidus and above it at the liquidus: a reading then implies a slightly higher enthalpy near the
solidus and a slightly lower one near the liquidus, so a decision taken on the smooth map errs on
the late side either way.

:func:`thermal_sym` builds, once per robot and substep count (``functools.lru_cache``), the step,
its Jacobians ``df/dx`` and ``df/dtheta``, and Functions that return all three in one call, for
one segment or both (through the Python API a call costs ~10-50 us of argument conversion,
through a bound buffer ~1 us; see :func:`bind`).

The thermistor reading (the measurement) is linear in ``T_s`` inside the thermistor's range;
its ADC is :mod:`twosr_mpc.model.sensors`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from twosr_mpc.config.params import Robot
from twosr_mpc.errors import InputError, require_count
from twosr_mpc.model.bound import bind
from twosr_mpc.model.thermal import segment_constants

__all__ = ["STATE_NAMES", "PARAM_NAMES", "NX", "NP", "SMOOTHING_K", "MAX_SUBSTEPS",
           "ThermalSym", "thermal_sym", "substeps_for", "smoothing_error_c", "bind",
           "metal_temperature_c"]

STATE_NAMES = ("enthalpy_j", "coil_c", "rod_c", "sensor_c")
"""The state of one segment, in order."""

PARAM_NAMES = ("ambient_c", "power_scale", "loss_scale")
"""The parameters of one segment, in order."""

NX = len(STATE_NAMES)
NP = len(PARAM_NAMES)

SMOOTHING_K = 0.02
"""Width of the softplus at the two kinks of the enthalpy -> temperature map, in kelvin of
sensible heating (``w = SMOOTHING_K * C_m`` joules)."""

MAX_SUBSTEPS = 1000
"""Most substeps one step may take (a 0.02 s period has 1 at the prototype's 0.05 s limit)."""


@dataclass(frozen=True)
class ThermalSym:
    """CasADi Functions of one segment's discrete-time thermal model (see the module docstring).

    Attributes
    ----------
    step : casadi.Function
        ``(x[4], theta[3], current_a, dt_s, spread_j) -> x_next[4]``.
    jac_x, jac_theta : casadi.Function
        Same inputs; ``df/dx`` (4 x 4) and ``df/dtheta`` (4 x 3).
    linearised : casadi.Function
        ``(z[7], current_a, dt_s, spread_j) -> [x_next; vec(df/dx); vec(df/dtheta)]``
        (4 + 16 + 12 = 32, the Jacobians column-major), ``z = [x; theta]``: what a filter needs
        in one call.
    linearised2 : casadi.Function
        ``linearised`` of both segments at once: ``(z (7, 2), current_a (1, 2), dt_s,
        spread_j (1, 2)) -> (32, 2)``, dense.
    metal_temperature : casadi.Function
        The smooth map ``(H, spread_j) -> T_m`` (°C).
    n_substeps : int
        Substeps of every step.
    smoothing_j : float
        The minimum smoothing width ``w0`` (J).
    """

    step: ca.Function
    jac_x: ca.Function
    jac_theta: ca.Function
    linearised: ca.Function
    linearised2: ca.Function
    metal_temperature: ca.Function
    n_substeps: int
    smoothing_j: float


def _ramp(u: Any, width: Any) -> Any:
    """``E[max(U, 0)]`` for ``U ~ N(u, width^2)``: ``u Phi(u / width) + width phi(u / width)``,
    the ramp smoothed by a Gaussian (its slope ``Phi(u / width)``)."""
    r = u / width
    return u * 0.5 * (1.0 + ca.erf(r / math.sqrt(2.0))) + width * ca.exp(-0.5 * r * r) / (
        math.sqrt(2.0 * math.pi))


def _smooth_map(robot: Robot) -> tuple[Any, Any, Any, float]:
    """(H symbol, spread symbol, smooth T_m(H), minimum width w0) of ``robot``."""
    th = robot.thermal
    k = segment_constants(robot)
    h_liq, c_m = k.liquid_enthalpy_j, k.metal_heat_capacity_j_k
    s_s, s_m = 1.0 / c_m, (th.melting_point_c - th.solidus_c) / h_liq
    w0 = SMOOTHING_K * c_m
    hh = ca.SX.sym("H")
    spread = ca.SX.sym("spread_j")
    width = ca.sqrt(spread * spread + w0 * w0)
    t_m = th.solidus_c + s_m * hh + (s_s - s_m) * (_ramp(hh - h_liq, width) - _ramp(-hh, width))
    return hh, spread, t_m, w0


def smoothing_error_c(robot: Robot) -> float:
    """Largest error of the smooth enthalpy -> temperature map (°C), at a kink.

    Parameters
    ----------
    robot : Robot

    Returns
    -------
    float
        ``(s_s - s_m) w0 / sqrt(2 pi)``, with no spread.
    """
    th = robot.thermal
    k = segment_constants(robot)
    s_s = 1.0 / k.metal_heat_capacity_j_k
    s_m = (th.melting_point_c - th.solidus_c) / k.liquid_enthalpy_j
    return (s_s - s_m) * SMOOTHING_K * k.metal_heat_capacity_j_k / math.sqrt(2.0 * math.pi)


def substeps_for(robot: Robot, dt_s: float) -> int:
    """Substeps of a step of ``dt_s``: FibreThermal's, the fewest no longer than
    ``max_substep_s``.

    Parameters
    ----------
    robot : Robot
    dt_s : float
        Step (s), > 0.

    Returns
    -------
    int

    Raises
    ------
    InputError
        For a step that is not a finite positive number, or that needs more than
        :data:`MAX_SUBSTEPS` substeps.
    """
    if isinstance(dt_s, (bool, np.bool_)) or not isinstance(dt_s, (int, float, np.number)) or not (
            0.0 < float(dt_s) < math.inf):
        raise InputError(f"dt_s must be a finite number > 0, got {dt_s!r}")
    n = max(1, math.ceil(float(dt_s) / robot.thermal.max_substep_s - 1e-9))
    if n > MAX_SUBSTEPS:
        raise InputError(f"dt_s {float(dt_s):g} needs {n} substeps of at most "
                         f"{robot.thermal.max_substep_s:g} s, more than {MAX_SUBSTEPS}")
    return n


@functools.lru_cache(maxsize=32)
def thermal_sym(robot: Robot, n_substeps: int = 1) -> ThermalSym:
    """The CasADi model of one segment of ``robot``, with ``n_substeps`` substeps a step.

    Parameters
    ----------
    robot : Robot
    n_substeps : int
        Equal substeps of every step, from 1 to :data:`MAX_SUBSTEPS` (:func:`substeps_for` gives
        FibreThermal's for a step).

    Returns
    -------
    ThermalSym

    Raises
    ------
    InputError
        For a substep count that is not an integer from 1 to :data:`MAX_SUBSTEPS`.
    """
    n = require_count(n_substeps, "n_substeps", minimum=1)
    if n > MAX_SUBSTEPS:
        raise InputError(f"n_substeps must be at most {MAX_SUBSTEPS}, got {n}")
    th = robot.thermal
    k = segment_constants(robot)
    hh, sp_sym, t_m_expr, w0 = _smooth_map(robot)
    t_metal = ca.Function("metal_temperature", [hh, sp_sym], [t_m_expr], ["H", "spread_j"],
                          ["T_m"])

    x = ca.SX.sym("x", NX)
    theta = ca.SX.sym("theta", NP)
    cur = ca.SX.sym("current_a")
    dt = ca.SX.sym("dt_s")
    spread = ca.SX.sym("spread_j")
    h = dt / n
    c_c, c_r = k.coil_heat_capacity_j_k, k.rod_heat_capacity_j_k
    g_cr, g_cm = k.coil_rod_conductance_w_k, th.coil_metal_conductance_w_k
    t_a, p, g = theta[0], theta[1], theta[2]
    g_ma = g * th.metal_ambient_conductance_w_k
    # the substep's constants (FibreThermal._coefficients, with h symbolic)
    a_s = 1.0 - ca.exp(-h / th.thermistor_time_constant_s)
    inv_r = 1.0 / (c_r / h + g_cr)
    r_tr, r_tc = c_r / h * inv_r, g_cr * inv_r
    inv_c = 1.0 / (c_c / h + g_cm + g_cr * (1.0 - r_tc))
    c_tc, c_tm, c_tr = c_c / h * inv_c, g_cm * inv_c, g_cr * r_tr * inv_c
    r_c0 = th.coil_resistance_ohm * (1.0 - th.coil_tempco_per_k * th.resistance_ref_c)
    r_c1 = th.coil_resistance_ohm * th.coil_tempco_per_k
    hm, tc, tr, ts = x[0], x[1], x[2], x[3]
    i2 = cur * cur
    for _ in range(n):
        tm = t_metal(hm, spread)
        ts = ts + a_s * (tm - ts)
        heat = p * (r_c0 + r_c1 * tc) * i2
        tc = c_tc * tc + inv_c * heat + c_tm * tm + c_tr * tr
        tr = r_tr * tr + r_tc * tc
        hm = hm + h * g_cm * tc - h * (g_cm + g_ma) * tm + h * g_ma * t_a
    x_next = ca.vertcat(hm, tc, tr, ts)
    a_mat = ca.jacobian(x_next, x)
    b_mat = ca.jacobian(x_next, theta)
    args, names = [x, theta, cur, dt, spread], ["x", "theta", "current_a", "dt_s", "spread_j"]
    opts = {"cse": True}
    step = ca.Function("thermal_step", args, [x_next], names, ["x_next"], opts)
    jac_x = ca.Function("thermal_jac_x", args, [a_mat], names, ["A"], opts)
    jac_theta = ca.Function("thermal_jac_theta", args, [b_mat], names, ["B"], opts)
    z = ca.SX.sym("z", NX + NP)
    packed = ca.densify(ca.vertcat(x_next, ca.vec(a_mat), ca.vec(b_mat)))
    sub = ca.substitute(packed, ca.vertcat(x, theta), z)
    lin = ca.Function("thermal_linearised", [z, cur, dt, spread], [sub],
                      ["z", "current_a", "dt_s", "spread_j"], ["out"], opts)
    z2 = ca.SX.sym("z2", NX + NP, 2)
    cur2 = ca.SX.sym("current2", 1, 2)
    dt2 = ca.SX.sym("dt2")
    spread2 = ca.SX.sym("spread2", 1, 2)
    both = ca.densify(ca.horzcat(lin(z2[:, 0], cur2[0], dt2, spread2[0]),
                                 lin(z2[:, 1], cur2[1], dt2, spread2[1])))
    lin2 = ca.Function("thermal_linearised2", [z2, cur2, dt2, spread2], [both],
                       ["z", "current_a", "dt_s", "spread_j"], ["out"], opts)
    return ThermalSym(step=step, jac_x=jac_x, jac_theta=jac_theta, linearised=lin,
                      linearised2=lin2, metal_temperature=t_metal, n_substeps=n,
                      smoothing_j=w0)


def metal_temperature_c(robot: Robot, enthalpy_j: Any) -> np.ndarray:
    """The exact (piecewise linear) metal temperature of an enthalpy, as FibreThermal's.

    Parameters
    ----------
    robot : Robot
    enthalpy_j : array_like
        Metal enthalpy (J, zero at the solidus).

    Returns
    -------
    numpy.ndarray
        Temperature (°C), of the shape of ``enthalpy_j``.
    """
    th = robot.thermal
    k = segment_constants(robot)
    hm = np.asarray(enthalpy_j, dtype=float)
    f = np.clip(hm / k.liquid_enthalpy_j, 0.0, 1.0)
    return (th.solidus_c + (th.melting_point_c - th.solidus_c) * f
            + (hm - k.liquid_enthalpy_j * f) / k.metal_heat_capacity_j_k)
