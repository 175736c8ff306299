"""Loop margins of the cascaded PI thermal control, linearised about an operating point
(python-control)."""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from twosr_mpc.config.params import Robot
from twosr_mpc.errors import InputError
from twosr_mpc.model.thermal import segment_constants

__all__ = ["loop_margins"]


def _operating_point(robot: Robot, metal_c: float) -> dict[str, float]:
    """Steady state that holds the metal at ``metal_c`` (liquid or solid, not mushy)."""
    th = robot.thermal
    k = segment_constants(robot)
    power = th.metal_ambient_conductance_w_k * (metal_c - th.ambient_c)
    coil_c = metal_c + power / th.coil_metal_conductance_w_k
    r_c = th.coil_resistance_ohm * (1.0 + th.coil_tempco_per_k * (coil_c - th.resistance_ref_c))
    current = math.sqrt(power / r_c)
    r_tot = r_c + k.lead_resistance_ohm
    return {"metal_c": metal_c, "coil_c": coil_c, "power_w": power, "current_a": current,
            "voltage_v": current * r_tot, "coil_resistance_ohm": r_c,
            "circuit_resistance_ohm": r_tot}


def _loops(robot: Robot, metal_c: float) -> tuple[Any, Any, dict[str, float]]:
    """Open loops (inner, outer) linearised about holding the metal at ``metal_c``."""
    import control  # python-control imports matplotlib: only when the margins are asked for

    th = robot.thermal
    k = segment_constants(robot)
    op = _operating_point(robot, metal_c)
    s = control.tf("s")
    # inner: PI on the driver lag and the circuit resistance
    c_i = th.inner_kp_v_per_a + th.inner_ki_v_per_a_s / s
    p_i = (1.0 / op["circuit_resistance_ohm"]) / (th.driver_time_constant_s * s + 1.0)
    inner_open = c_i * p_i
    inner_closed = control.feedback(inner_open, 1)
    # outer: thermal nodes (coil, metal, rod, sensor) linearised, input the current
    i0 = op["current_a"]
    c_c, c_r = k.coil_heat_capacity_j_k, k.rod_heat_capacity_j_k
    c_m = k.metal_heat_capacity_j_k
    g_cm, g_cr, g_ma = th.coil_metal_conductance_w_k, k.coil_rod_conductance_w_k, \
        th.metal_ambient_conductance_w_k
    dp_dt = th.coil_resistance_ohm * th.coil_tempco_per_k * i0 ** 2
    tau_s = th.thermistor_time_constant_s
    a = np.array([
        [(dp_dt - g_cm - g_cr) / c_c, g_cm / c_c, g_cr / c_c, 0.0],
        [g_cm / c_m, -(g_cm + g_ma) / c_m, 0.0, 0.0],
        [g_cr / c_r, 0.0, -g_cr / c_r, 0.0],
        [0.0, 1.0 / tau_s, 0.0, -1.0 / tau_s],
    ])
    b = np.array([[2.0 * op["coil_resistance_ohm"] * i0 / c_c], [0.0], [0.0], [0.0]])
    plant = control.ss(a, b, np.array([[0.0, 0.0, 0.0, 1.0]]), np.zeros((1, 1)))
    c_o = th.outer_kp_a_per_k + th.outer_ki_a_per_k_s / s
    outer_open = control.series(c_o, inner_closed, plant)
    return inner_open, outer_open, op


#: A step response has risen when it reaches this fraction of its final value, and settled
#: when it stays within SETTLING_BAND of it (python-control's step_info definitions).
_RISE_FRACTION = 0.9


_SETTLING_BAND = 0.02


def _rises_and_settles(y: np.ndarray, final: float) -> bool:
    """Whether a step response y (towards ``final``) rises past 90 % and ends within 2 % of its
    final value inside the simulated horizon, as python-control's step_info needs."""
    if not (np.all(np.isfinite(y)) and math.isfinite(final) and final != 0.0):
        return False
    rel = y / final
    return bool(np.any(rel >= _RISE_FRACTION) and abs(rel[-1] - 1.0) <= _SETTLING_BAND)


def _overshoot_pct(y: np.ndarray, final: float) -> float:
    if not (np.all(np.isfinite(y)) and math.isfinite(final) and final != 0.0):
        return math.inf
    return float(max(0.0, (np.max(y / final) - 1.0) * 100.0))


def _loop_summary(open_loop: Any, horizon_s: float) -> dict[str, float]:
    import control

    gm, pm, _sm, w_pc, w_gc, _wms = control.stability_margins(open_loop)
    closed = control.feedback(open_loop, 1)
    t = np.linspace(0.0, horizon_s, 4001)
    resp = control.step_response(closed, t)
    y = np.squeeze(resp.outputs)
    final = float(np.real(control.dcgain(closed)))
    if _rises_and_settles(y, final):
        info = control.step_info(y, t, final_output=final)
    else:  # too slow for the horizon (or unstable): the times are longer than it
        info = {"RiseTime": math.inf, "SettlingTime": math.inf,
                "Overshoot": _overshoot_pct(y, final)}
    gm_db = math.inf if not math.isfinite(gm) or gm <= 0 else 20.0 * math.log10(gm)
    return {
        "gain_margin_db": float(gm_db),
        "phase_margin_deg": float(pm),
        "gain_crossover_rad_s": float(w_gc),
        "phase_crossover_rad_s": float(w_pc) if math.isfinite(w_pc) else math.inf,
        "rise_time_s": float(info["RiseTime"]),
        "settling_time_s": float(info["SettlingTime"]),
        "overshoot_pct": float(info["Overshoot"]),
    }


@functools.lru_cache(maxsize=32)
def _loop_margins(robot: Robot, metal_c: float) -> dict[str, Any]:
    inner_open, outer_open, op = _loops(robot, metal_c)
    th = robot.thermal
    inner = _loop_summary(inner_open, 20.0 * th.driver_time_constant_s)
    outer = _loop_summary(outer_open, 4.0 * th.melt_time_s)
    return {"inner": inner, "outer": outer, "operating_point": op}


def loop_margins(robot: Robot, operating_c: float | None = None) -> dict[str, Any]:
    """Stability margins and step responses of the linearised inner and outer loops.

    The loops are linearised about the steady state that holds the metal at ``operating_c``
    (default the soft set-point, molten). Inner loop: PI on the driver lag and the heater
    circuit's resistance at that coil temperature. Outer loop: PI on the closed inner loop, the
    linearised thermal nodes (the Joule power's sensitivity to the current and to the coil's
    resistance) and the thermistor lag. The mushy range is excluded (its latent heat makes the
    metal's capacity ~60 times larger, which only lowers the loop gain).

    Parameters
    ----------
    robot : Robot
    operating_c : float, optional
        Metal temperature held (°C): above the ambient (the heater must be on) and outside the
        mushy range.

    Returns
    -------
    dict
        ``"inner"`` and ``"outer"``, each with ``gain_margin_db`` (``inf`` when the phase never
        reaches -180°), ``phase_margin_deg``, ``gain_crossover_rad_s``, ``phase_crossover_rad_s``,
        and the closed loop's unit-step ``rise_time_s`` (10-90 %), ``settling_time_s`` (2 %),
        ``overshoot_pct`` (the two times ``inf`` when the response has not risen and settled
        within the simulated horizon: 20 driver time constants inner, 4 melt times outer);
        ``"operating_point"`` with the steady temperatures, current, voltage and power.

    Raises
    ------
    InputError
        For an operating temperature that is not above the ambient or is in the mushy range.
    """
    th = robot.thermal
    metal_c = th.soft_setpoint_c if operating_c is None else float(operating_c)
    if not (th.ambient_c < metal_c < th.thermistor_max_c) or (
            th.solidus_c <= metal_c <= th.melting_point_c):
        raise InputError(f"operating_c must be above the ambient {th.ambient_c:g} C, below "
                         f"{th.thermistor_max_c:g} C and outside the mushy range "
                         f"[{th.solidus_c:g}, {th.melting_point_c:g}] C, got {operating_c!r}")
    out = _loop_margins(robot, metal_c)
    return {key: dict(value) for key, value in out.items()}
