"""Thermal model of the variable-stiffness segments and their cascaded PI heater control.

Each segment (VSS1, VSS2) is a 40 mm silicone fibre: a heater coil of 0.1 mm magnet wire on a
5 mm silicone rod, Field's metal in the annulus between the rod and a 7/8 mm silicone tube, and an
NTC thermistor in the metal (paper §II-A, §IV). The parameters are the ``[thermal]`` section of
the robot file; :func:`segment_constants` derives the heat capacities from the construction.

Model (per segment; three thermal nodes, the current and the controller's two integrators)
-----------------------------------------------------------------------------------------

Nodes: the coil ``c`` (copper and enamel, in contact with the metal), the metal ``m`` (Field's
metal and the silicone tube around it, which is thin and conducts much better than it loses) and
the silicone rod core ``r`` that the coil is wound on::

    C_c dT_c/dt = R_c(T_c) I^2 - G_cm (T_c - T_m) - G_cr (T_c - T_r)
    dH/dt       = G_cm (T_c - T_m) - G_ma (T_m - T_a)
    C_r dT_r/dt = G_cr (T_c - T_r),        G_cr = 8 pi k_silicone l

``R_c(T) = R_c,ref (1 + alpha (T - T_ref))`` is the coil's copper resistance (the paper's
4.9 -> 5.6 V at a constant 0.9 A is this temperature coefficient). The metal node's enthalpy
``H`` (J, zero for solid metal at the solidus) gives both its temperature and its melt fraction
``f``; the phase change is spread over the mushy range
[T_sol, T_liq] = [solidus_c, melting_point_c]::

    H_liq = C_m (T_liq - T_sol) + L,     f = clip(H / H_liq, 0, 1),
    T_m   = T_sol + (T_liq - T_sol) f + (H - H_liq f) / C_m

so ``T_m`` rises at the sensible rate below the solidus and above the liquidus and crawls across
the 1 K mushy range while ``f`` goes from 0 to 1 (latent heat ``L``).

Heater circuit: a PWM voltage ``V`` in [0, supply_voltage_v] drives the coil and the leads,
``R = R_c(T_c) + R_leads``, through the driver's first-order lag ``tau_d dI/dt = V / R - I``; only
``R_c I^2`` heats the segment. An open heater carries no current whatever the voltage.

Thermistor: a first-order lag ``tau_s`` on ``T_m``, mapped linearly from
[thermistor_min_c, thermistor_max_c] to [thermistor_min_v, thermistor_max_v] and clipped to that
range. A reading at or beyond either end is out of range (:attr:`FibreThermal.sensor_fault`);
the controller then turns the heater off (the range exists "to avoid overheating the copper
coil", §IV). Faults: ``"thermistor_open"`` reads the bottom of the range (an open NTC on the
high side of its divider reads infinitely cold), ``"thermistor_stuck"`` freezes the reading,
``"heater_open"`` lets no current flow.

Control (cascaded PI, measured temperature in, PWM voltage out):

* outer loop: ``I_ref = sat_[0, I_max](Kp_o e + z_o)``, ``e = T_set - T_measured``;
  ``dz_o/dt = Ki_o e + (I_ref - u_o) / T_t`` (back-calculation anti-windup), ``z_o >= 0``;
* inner loop: ``V = sat_[0, V_max](Kp_i (I_ref - I) + z_i)``; when the voltage saturates the
  integrator is reset so that the unsaturated output equals the limit (clamping).

At the rigid set-point the measured temperature is above it while the segment cools, so the
current is zero and the tracking term keeps the outer integrator at the edge of saturation
(never negative); once cooled the loop holds the set-point if the room is colder.

Integration: each call of :meth:`FibreThermal.step` is split into equal substeps no longer than
``max_substep_s`` (the controller acts once a substep, holding its outputs over it). In a
substep the thermistor lag and the tracking term are exact (exponential), the electrical lag
and the inner PI are solved by backward Euler together with the voltage limit (exact at steady
state and stable for any step: the inner loop is ~1000 times faster than the thermal nodes),
the stiff coil node (time constant 0.04 s) and the rod are implicit and the enthalpy explicit
(its time constants are 10 s and more); the discrete heat flows balance exactly. Both segments'
states are held in one numpy array; a step advances the two rows with scalar arithmetic, which
for two elements is about ten times faster than numpy's per-call overhead allows (300 s of both
segments at 0.02 s steps take ~0.1 s).
"""

from __future__ import annotations

import copy as _copy
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from twosr_mpc.config.params import CONTROL_PERIOD_S, Robot
from twosr_mpc.errors import InputError

__all__ = ["FAULTS", "MELT_EPS", "SegmentConstants", "segment_constants", "thermistor_voltage_v",
           "thermistor_temperature_c", "FibreThermal", "transition_times", "time_until",
           "request_setpoints"]

FAULTS = ("thermistor_open", "thermistor_stuck", "heater_open")
"""Faults that :meth:`FibreThermal.inject` accepts."""

MELT_EPS = 1e-6
"""A segment is soft when its melt fraction is >= 1 - MELT_EPS, rigid when it is <= MELT_EPS."""


COPPER_RESISTIVITY_OHM_M = 1.72e-8
"""Copper at 20 °C; only used to report the coil's wire length."""

_TARGETS = ("soft", "rigid")


@dataclass(frozen=True)
class SegmentConstants:
    """Quantities of one segment derived from the ``[thermal]`` parameters.

    Attributes
    ----------
    metal_volume_m3, metal_mass_kg : float
        Field's metal in the annulus between the rod and the tube over the segment length.
    metal_heat_capacity_j_k : float
        Sensible heat capacity of the metal node: the metal and the silicone tube.
    latent_heat_j : float
        Latent heat of the whole metal charge.
    liquid_enthalpy_j : float
        Enthalpy of the metal node at the liquidus, from solid at the solidus (``H_liq``).
    rod_heat_capacity_j_k, coil_heat_capacity_j_k : float
    coil_rod_conductance_w_k : float
        ``8 pi k l``: from the coil at the rod's surface to the rod's mean temperature.
    lead_resistance_ohm : float
        The heater circuit's resistance outside the segment (leads, driver).
    coil_wire_length_m : float
        Length of 0.1 mm copper wire that gives the coil's resistance (for reference).
    """

    metal_volume_m3: float
    metal_mass_kg: float
    metal_heat_capacity_j_k: float
    latent_heat_j: float
    liquid_enthalpy_j: float
    rod_heat_capacity_j_k: float
    coil_heat_capacity_j_k: float
    coil_rod_conductance_w_k: float
    lead_resistance_ohm: float
    coil_wire_length_m: float


@functools.lru_cache(maxsize=32)
def segment_constants(robot: Robot) -> SegmentConstants:
    """Heat capacities, latent heat and conductances of one segment of ``robot``.

    Parameters
    ----------
    robot : Robot

    Returns
    -------
    SegmentConstants
    """
    th = robot.thermal
    length_m = robot.geometry.segment_length_m
    ring = math.pi / 4.0 * length_m
    metal_v = ring * (th.tube_inner_diameter_m ** 2 - th.rod_diameter_m ** 2)
    tube_v = ring * (th.tube_outer_diameter_m ** 2 - th.tube_inner_diameter_m ** 2)
    rod_v = ring * th.rod_diameter_m ** 2
    silicone_c = th.silicone_density_kg_m3 * th.silicone_specific_heat_j_kg_k
    mass = metal_v * th.metal_density_kg_m3
    c_m = mass * th.metal_specific_heat_j_kg_k + tube_v * silicone_c
    latent = mass * th.metal_latent_heat_j_kg
    wire_area = math.pi / 4.0 * th.wire_diameter_m ** 2
    return SegmentConstants(
        metal_volume_m3=metal_v,
        metal_mass_kg=mass,
        metal_heat_capacity_j_k=c_m,
        latent_heat_j=latent,
        liquid_enthalpy_j=c_m * (th.melting_point_c - th.solidus_c) + latent,
        rod_heat_capacity_j_k=rod_v * silicone_c,
        coil_heat_capacity_j_k=th.coil_heat_capacity_j_k,
        coil_rod_conductance_w_k=8.0 * math.pi * th.silicone_conductivity_w_m_k * length_m,
        lead_resistance_ohm=th.circuit_resistance_ohm - th.coil_resistance_ohm,
        coil_wire_length_m=th.coil_resistance_ohm * wire_area / COPPER_RESISTIVITY_OHM_M,
    )


def thermistor_voltage_v(robot: Robot, temperature_c: Any) -> np.ndarray:
    """The thermistor channel's reading (V) for a temperature, clipped to its range.

    Parameters
    ----------
    robot : Robot
    temperature_c : array_like
        Temperature at the thermistor (°C).

    Returns
    -------
    numpy.ndarray
        ``thermistor_min_v`` at ``thermistor_min_c`` and below, ``thermistor_max_v`` at
        ``thermistor_max_c`` and above, linear in between.
    """
    th = robot.thermal
    t = np.asarray(temperature_c, dtype=float)
    span_c = th.thermistor_max_c - th.thermistor_min_c
    scale = (th.thermistor_max_v - th.thermistor_min_v) / span_c
    v = th.thermistor_min_v + (t - th.thermistor_min_c) * scale
    return np.clip(v, th.thermistor_min_v, th.thermistor_max_v)


def thermistor_temperature_c(robot: Robot, voltage_v: Any) -> np.ndarray:
    """The temperature (°C) that a thermistor reading stands for: the inverse of the mapping.

    Readings outside [thermistor_min_v, thermistor_max_v] are clipped first, so the result is
    always within the thermistor's range.
    """
    th = robot.thermal
    v = np.clip(np.asarray(voltage_v, dtype=float), th.thermistor_min_v, th.thermistor_max_v)
    span_v = th.thermistor_max_v - th.thermistor_min_v
    scale = (th.thermistor_max_c - th.thermistor_min_c) / span_v
    return th.thermistor_min_c + (v - th.thermistor_min_v) * scale


def _as_floats(value: Any, name: str) -> np.ndarray:
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be numbers, got {value!r}") from None


def _per_segment(value: Any, name: str) -> np.ndarray:
    arr = _as_floats(value, name)
    if arr.shape == ():
        arr = np.full(2, float(arr))
    if arr.shape != (2,):
        raise InputError(f"{name} must be a number or 2 numbers (one per segment), "
                         f"got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite, got {arr.tolist()}")
    return arr.copy()


def _check_segment(segment: Any) -> int:
    if isinstance(segment, (bool, np.bool_)) or not isinstance(segment, (int, np.integer)) or (
            segment not in (0, 1)):
        raise InputError(f"segment must be 0 (VSS1) or 1 (VSS2), got {segment!r}")
    return int(segment)


# state layout: one row per segment
_H, _TS, _ZO, _ZI, _I, _TC, _TR, _E, _MEAS, _V, _IREF = range(11)
_NX = 11


class SegmentLike(Protocol):
    """What the substep constants read of a segment's constants (:class:`SegmentConstants`,
    or the nodal model's ``NodalConstants`` of the whole segment)."""

    @property
    def metal_heat_capacity_j_k(self) -> float: ...
    @property
    def liquid_enthalpy_j(self) -> float: ...
    @property
    def coil_heat_capacity_j_k(self) -> float: ...
    @property
    def rod_heat_capacity_j_k(self) -> float: ...
    @property
    def coil_rod_conductance_w_k(self) -> float: ...
    @property
    def lead_resistance_ohm(self) -> float: ...


def request_setpoints(robot: Robot, sigma: Any, warm: Any = (False, False)) -> np.ndarray:
    """The heater set-points of a request (°C), shape (2,): ``soft_setpoint_c`` for a segment
    requested soft (``sigma`` 1), ``warm_setpoint_c`` for one requested rigid and kept warm,
    ``rigid_setpoint_c`` otherwise."""
    th = robot.thermal
    return np.array([th.soft_setpoint_c if int(sigma[j]) else
                     th.warm_setpoint_c if warm[j] else th.rigid_setpoint_c for j in (0, 1)])


def check_setpoints(robot: Robot, setpoints_c: Any) -> np.ndarray:
    """The two set-points as floats (°C), or :class:`~twosr_mpc.errors.InputError` for a shape
    other than (2,), a non-finite value or one outside the thermistor range."""
    sp = _as_floats(setpoints_c, "setpoints_c")
    if sp.shape != (2,):
        raise InputError(f"setpoints_c must have shape (2,), got {sp.shape}")
    th = robot.thermal
    a, b = sp.tolist()
    lo, hi = th.thermistor_min_c, th.thermistor_max_c
    if not (lo <= a <= hi and lo <= b <= hi):
        if not (math.isfinite(a) and math.isfinite(b)):
            raise InputError(f"setpoints_c must be finite, got {[a, b]}")
        raise InputError(f"setpoints_c must be within the thermistor range [{lo:g}, {hi:g}] C, "
                         f"got {[a, b]}")
    return sp


def substep_count(robot: Robot, dt_s: Any) -> int:
    """Equal substeps, each no longer than ``max_substep_s``, that a step of ``dt_s`` is split
    into; :class:`~twosr_mpc.errors.InputError` unless ``dt_s`` is a finite number > 0."""
    if isinstance(dt_s, bool) or not isinstance(dt_s, (int, float, np.number)) or not (
            0.0 < float(dt_s) < math.inf):
        raise InputError(f"dt_s must be finite and > 0, got {dt_s!r}")
    return max(1, math.ceil(float(dt_s) / robot.thermal.max_substep_s - 1e-9))


def node_coefficients(robot: Robot, k: SegmentLike, h: float) -> tuple[float, ...]:
    """Constants of one substep of length ``h`` shared by the lumped and the nodal segment:
    melt fraction and metal temperature from the enthalpy, the thermistor's lag and range, the
    coil's resistance, and the implicit coil and rod nodes (:func:`heater_substep` has the
    heater loop's own, :func:`heater_coefficients`)."""
    th = robot.thermal
    c_c, c_r = k.coil_heat_capacity_j_k, k.rod_heat_capacity_j_k
    g_cr = k.coil_rod_conductance_w_k
    g_cm = th.coil_metal_conductance_w_k
    h_liq, c_m = k.liquid_enthalpy_j, k.metal_heat_capacity_j_k
    # coil and rod implicit together: T_r' = r_tr T_r + r_tc T_c' substituted into the coil
    inv_r = 1.0 / (c_r / h + g_cr)
    r_tr, r_tc = c_r / h * inv_r, g_cr * inv_r
    inv_c = 1.0 / (c_c / h + g_cm + g_cr * (1.0 - r_tc))
    return (
        1.0 / h_liq,                                            # f = H / H_liq
        th.solidus_c, 1.0 / c_m, th.melting_point_c - th.solidus_c - h_liq / c_m,  # T_m
        1.0 - math.exp(-h / th.thermistor_time_constant_s),     # thermistor lag
        th.thermistor_min_c, th.thermistor_max_c,
        th.coil_resistance_ohm * (1.0 - th.coil_tempco_per_k * th.resistance_ref_c),
        th.coil_resistance_ohm * th.coil_tempco_per_k,         # R_c(T_c) = r_c0 + r_c1 T_c
        h,
        c_c / h * inv_c, inv_c, g_cm * inv_c, g_cr * r_tr * inv_c,  # coil, implicit
        r_tr, r_tc,                                             # rod, implicit
    )


def heater_coefficients(robot: Robot, k: SegmentLike, h: float) -> tuple[float, ...]:
    """Constants of one substep of length ``h`` of the cascaded PI heater loop
    (:func:`heater_substep`)."""
    th = robot.thermal
    a_d = h / th.driver_time_constant_s
    a_t = 1.0 - math.exp(-h / th.outer_tracking_time_s)
    return (
        th.thermistor_min_c, th.thermistor_max_c, th.outer_kp_a_per_k, th.max_current_a,
        1.0 - a_t, h * th.outer_ki_a_per_k_s - a_t * th.outer_kp_a_per_k, a_t,  # z_o
        k.lead_resistance_ohm, a_d, th.inner_kp_v_per_a + h * th.inner_ki_v_per_a_s,
        1.0 + a_d, 1.0 / (1.0 + a_d), th.supply_voltage_v, th.inner_kp_v_per_a,
    )


def heater_substep(c: tuple[float, ...], sp: float, meas: float, zo: float, zi: float,
                   i: float, r_c: float, heater_ok: bool
                   ) -> tuple[float, float, float, float, float]:
    """One substep of a segment's cascaded PI heater loop, in scalars: the outer loop (reading
    to current set-point, with back-calculation) and the inner one (backward Euler through the
    driver's lag and the coil of resistance ``r_c``, with the voltage limit and its integrator
    reset). ``c`` is :func:`heater_coefficients`'s. Returns ``(zo, zi, i, v, iref)``: the new
    integrator states, coil current, voltage and current set-point; a reading outside the
    thermistor range turns the heater off, an open heater (``heater_ok`` false) passes no
    current."""
    (lo, hi, kp_o, i_max, zo_keep, zo_e, a_t, r_lead, a_d, kk, one_ad, inv_one_ad, v_max,
     kp_i) = c
    e = sp - meas
    u = zo + kp_o * e
    iref = 0.0 if u < 0.0 else i_max if u > i_max else u
    if not lo < meas < hi:  # reading out of range: heater off
        iref = 0.0
    zo = zo * zo_keep + zo_e * e + a_t * iref
    if zo < 0.0:
        zo = 0.0
    g = a_d / (r_c + r_lead) if heater_ok else 0.0
    i_new = (i + g * (zi + kk * iref)) / (one_ad + g * kk)
    v = zi + kk * (iref - i_new)
    if v < 0.0 or v > v_max:
        v = 0.0 if v < 0.0 else v_max
        i_new = (i + g * v) * inv_one_ad
    zi = v - kp_i * (iref - i_new)  # the integrator, reset to the limit when saturated
    return zo, zi, i_new, v, iref


class FibreThermal:
    """Both segments' thermal state, heater circuit and cascaded PI controller.

    The state of both segments is one numpy array of shape (2, 11) (a row per segment: metal
    enthalpy, thermistor, the two integrators, current, coil and rod temperatures, energy, the
    reading, voltage and current set-point); the read-only properties return arrays of shape
    (2,). :meth:`step` advances the two rows with a scalar kernel: with two elements, numpy's
    per-call overhead (~0.4 us an operation) would cost ten times the arithmetic.

    Parameters
    ----------
    robot : Robot
    initial_c : float or array_like of 2 floats, optional
        Initial temperature of every node of each segment (°C); default the ambient.
    initial_melt : float or array_like of 2 floats, optional
        Initial melt fraction in [0, 1]. The metal's state is its enthalpy, of which the
        temperature and the melt fraction are two views: give either. Given alone, a fraction
        of 0 starts at ``initial_c`` (or the ambient), a positive one at the temperature in the
        mushy range that has it (the liquidus for 1). Given with ``initial_c``, the two must agree
        (0 below the solidus, 1 above the liquidus, linear between).

    Raises
    ------
    InputError
        For malformed, non-finite or inconsistent initial values, or a temperature outside the
        thermistor's range.

    Notes
    -----
    The controller starts idle (no current, integrators at zero); the last set-points are the
    rigid ones until :meth:`step` is called.
    """

    def __init__(self, robot: Robot, initial_c: Any = None, initial_melt: Any = None) -> None:
        self._robot = robot
        th = robot.thermal
        k = segment_constants(robot)
        self._k = k
        t_sol, t_liq = th.solidus_c, th.melting_point_c
        if initial_c is None:
            temp = np.full(2, th.ambient_c)
        else:
            temp = _per_segment(initial_c, "initial_c")
        if np.any(temp < th.thermistor_min_c) or np.any(temp > th.thermistor_max_c):
            raise InputError(f"initial_c must be within the thermistor range "
                             f"[{th.thermistor_min_c:g}, {th.thermistor_max_c:g}] C, "
                             f"got {temp.tolist()}")
        f_eq = np.clip((temp - t_sol) / (t_liq - t_sol), 0.0, 1.0)
        if initial_melt is not None:
            melt = _per_segment(initial_melt, "initial_melt")
            if np.any(melt < 0.0) or np.any(melt > 1.0):
                raise InputError(f"initial_melt must be within [0, 1], got {melt.tolist()}")
            if initial_c is None:
                temp = np.where(melt > 0.0, t_sol + melt * (t_liq - t_sol), temp)
            elif np.any(np.abs(melt - f_eq) > 1e-9):
                raise InputError(
                    f"initial_melt {melt.tolist()} disagrees with initial_c {temp.tolist()}: the "
                    f"melt fraction is 0 below {t_sol:g} C, 1 above {t_liq:g} C and linear between")
            f_eq = melt
        c_m, h_liq = k.metal_heat_capacity_j_k, k.liquid_enthalpy_j
        x = np.zeros((2, _NX))
        x[:, _H] = np.where(temp <= t_sol, c_m * (temp - t_sol),
                            np.where(temp >= t_liq, h_liq + c_m * (temp - t_liq), f_eq * h_liq))
        x[:, _TS] = x[:, _TC] = x[:, _TR] = x[:, _MEAS] = temp
        self._x = x
        self._setpoint = np.full(2, th.rigid_setpoint_c)
        self._stuck = [False, False]
        self._open = [False, False]
        self._heater_ok = [True, True]
        self._frozen = [0.0, 0.0]
        self._faults: list[set[str]] = [set(), set()]
        self._last_dt: Any = None
        self._nsub = 1
        self._coef: tuple[float, ...] = ()
        self._ctl: tuple[float, ...] = ()
        self._t = 0.0

    @classmethod
    def from_state(cls, robot: Robot, enthalpy_j: Any, coil_c: Any, rod_c: Any,
                   sensor_c: Any) -> FibreThermal:
        """A model in a given thermal state (e.g. an estimator's), its controller idle.

        Parameters
        ----------
        robot : Robot
        enthalpy_j : float or array_like of 2 floats
            Metal enthalpy of each segment (J, zero for solid metal at the solidus).
        coil_c, rod_c, sensor_c : float or array_like of 2 floats
            Coil, rod and thermistor bead temperatures (°C); the reading is the bead's,
            clipped to the thermistor range.

        Returns
        -------
        FibreThermal
            At time 0, no current, both integrators at zero, the rigid set-points, no faults.

        Raises
        ------
        InputError
            For values that are not finite numbers of shape () or (2,).
        """
        values = [_per_segment(v, name) for v, name in ((enthalpy_j, "enthalpy_j"),
                                                        (coil_c, "coil_c"), (rod_c, "rod_c"),
                                                        (sensor_c, "sensor_c"))]
        sim = cls(robot)
        th = robot.thermal
        for col, v in zip((_H, _TC, _TR, _TS), values, strict=True):
            sim._x[:, col] = v
        sim._x[:, _MEAS] = np.clip(values[3], th.thermistor_min_c, th.thermistor_max_c)
        return sim

    # ---------------------------------------------------------------- read-only state

    @property
    def time_s(self) -> float:
        """Simulated time since construction (s)."""
        return self._t

    @property
    def robot(self) -> Robot:
        """The robot whose parameters this model uses."""
        return self._robot

    @property
    def temperature_c(self) -> np.ndarray:
        """True metal temperature of each segment (°C), shape (2,)."""
        th = self._robot.thermal
        h_liq = self._k.liquid_enthalpy_j
        h = self._x[:, _H]
        f = np.clip(h / h_liq, 0.0, 1.0)
        return (th.solidus_c + (th.melting_point_c - th.solidus_c) * f
                + (h - h_liq * f) / self._k.metal_heat_capacity_j_k)

    @property
    def melt_fraction(self) -> np.ndarray:
        """Molten fraction of each segment's metal, in [0, 1], shape (2,)."""
        return np.clip(self._x[:, _H] / self._k.liquid_enthalpy_j, 0.0, 1.0)

    @property
    def coil_temperature_c(self) -> np.ndarray:
        """Heater coil temperature of each segment (°C), shape (2,)."""
        return self._x[:, _TC].copy()

    @property
    def rod_temperature_c(self) -> np.ndarray:
        """Silicone rod (core) temperature of each segment (°C), shape (2,)."""
        return self._x[:, _TR].copy()

    @property
    def measured_c(self) -> np.ndarray:
        """Temperature the controller sees: the thermistor reading converted back to °C (clipped
        to the thermistor range), shape (2,)."""
        return self._x[:, _MEAS].copy()

    @property
    def thermistor_v(self) -> np.ndarray:
        """Thermistor channel reading (V), within [thermistor_min_v, thermistor_max_v]."""
        return thermistor_voltage_v(self._robot, self._x[:, _MEAS])

    @property
    def sensor_fault(self) -> tuple[bool, bool]:
        """Per segment: the reading is at or beyond an end of the thermistor range."""
        th = self._robot.thermal
        lo, hi = th.thermistor_min_c, th.thermistor_max_c
        m0, m1 = self._x[:, _MEAS].tolist()
        return (not lo < m0 < hi, not lo < m1 < hi)

    @property
    def heater_current_a(self) -> np.ndarray:
        """Heater current (A), shape (2,)."""
        return self._x[:, _I].copy()

    @property
    def heater_voltage_v(self) -> np.ndarray:
        """PWM (average) voltage applied to the heater circuit (V), shape (2,)."""
        return self._x[:, _V].copy()

    @property
    def current_setpoint_a(self) -> np.ndarray:
        """Current set-point that the outer loop gives the inner loop (A), shape (2,)."""
        return self._x[:, _IREF].copy()

    @property
    def heater_energy_j(self) -> np.ndarray:
        """Electrical energy delivered to each heater circuit so far, the integral of V I (J)."""
        return self._x[:, _E].copy()

    @property
    def setpoint_c(self) -> np.ndarray:
        """The set-points of the last :meth:`step` (initially the rigid ones), shape (2,)."""
        return self._setpoint.copy()

    @property
    def stiffness(self) -> tuple[str, str]:
        """Per segment ``"rigid"`` (fully solid), ``"soft"`` (fully molten) or
        ``"transitioning"``."""
        h_liq = self._k.liquid_enthalpy_j
        out = []
        for h in self._x[:, _H].tolist():
            out.append("soft" if h >= (1.0 - MELT_EPS) * h_liq else
                       "rigid" if h <= MELT_EPS * h_liq else "transitioning")
        return (out[0], out[1])

    @property
    def faults(self) -> tuple[frozenset[str], frozenset[str]]:
        """Faults injected into each segment."""
        return (frozenset(self._faults[0]), frozenset(self._faults[1]))

    # ---------------------------------------------------------------- faults

    def inject(self, segment: int, fault: str) -> None:
        """Inject a fault into one segment from now on.

        Parameters
        ----------
        segment : {0, 1}
        fault : {"thermistor_open", "thermistor_stuck", "heater_open"}
            ``thermistor_open`` pins the reading at the bottom of the range (thermistor_min_v),
            ``thermistor_stuck`` freezes it at its present value, ``heater_open`` stops the
            current whatever the voltage.

        Raises
        ------
        InputError
            For an unknown fault or a segment other than 0 or 1.
        """
        j = _check_segment(segment)
        if fault not in FAULTS:
            raise InputError(f"unknown fault {fault!r}: choose one of {', '.join(FAULTS)}")
        if fault == "thermistor_stuck" and not self._stuck[j]:
            self._frozen[j] = float(self._x[j, _MEAS])
            self._stuck[j] = True
        elif fault == "thermistor_open":
            self._open[j] = True
            self._x[j, _MEAS] = self._robot.thermal.thermistor_min_c
        elif fault == "heater_open":
            self._heater_ok[j] = False
            self._x[j, _I] = 0.0
        self._faults[j].add(fault)

    def clear_faults(self, segment: int | None = None) -> None:
        """Repair one segment (or both with ``None``); the reading follows the sensor again
        from the next step."""
        for j in (0, 1) if segment is None else (_check_segment(segment),):
            self._stuck[j] = self._open[j] = False
            self._heater_ok[j] = True
            self._faults[j].clear()

    # ---------------------------------------------------------------- simulation

    def copy(self) -> FibreThermal:
        """An independent copy (state, controller and faults), e.g. to predict forward."""
        new = _copy.copy(self)
        new._x = self._x.copy()
        new._setpoint = self._setpoint.copy()
        new._stuck, new._open = list(self._stuck), list(self._open)
        new._heater_ok, new._frozen = list(self._heater_ok), list(self._frozen)
        new._faults = [set(s) for s in self._faults]
        return new

    def _coefficients(self, h: float) -> tuple[float, ...]:
        """Constants of one substep of length ``h`` (see :meth:`_advance`): the shared ones
        (:func:`node_coefficients`) and the metal's explicit enthalpy update."""
        th = self._robot.thermal
        g_cm, g_ma = th.coil_metal_conductance_w_k, th.metal_ambient_conductance_w_k
        return node_coefficients(self._robot, self._k, h) + (
            h * g_cm, h * (g_cm + g_ma), h * g_ma * th.ambient_c)

    def step(self, setpoints_c: Any, dt_s: float) -> None:
        """Advance both segments by ``dt_s`` with the given temperature set-points.

        Parameters
        ----------
        setpoints_c : array_like, shape (2,)
            Set-point of each segment's temperature loop (°C), e.g. the soft or rigid one,
            within the thermistor range.
        dt_s : float
            Time step (s), > 0. It is split into equal substeps no longer than
            ``max_substep_s``.

        Raises
        ------
        InputError
            For set-points that are not of shape (2,), non-finite or outside the thermistor
            range, or a ``dt_s`` that is not a finite positive number.
        """
        sp = check_setpoints(self._robot, setpoints_c)
        a, b = sp.tolist()
        key = (dt_s.__class__, dt_s)
        if key != self._last_dt:
            n = substep_count(self._robot, dt_s)
            h = float(dt_s) / n
            self._coef = self._coefficients(h)
            self._ctl = heater_coefficients(self._robot, self._k, h)
            self._nsub = n
            self._last_dt = key
        self._setpoint = sp
        rows = self._x.tolist()
        self._x = np.array([self._advance(rows[0], a, 0), self._advance(rows[1], b, 1)])
        self._t += float(dt_s)

    def _advance(self, row: list[float], sp: float, j: int) -> list[float]:
        """One segment over ``self._nsub`` substeps: the model's equations, in scalars."""
        (inv_hl, t_sol, inv_cm, t_off, a_s, lo, hi, r_c0, r_c1, h, c_tc, c_p, c_tm, c_tr, r_tr,
         r_tc, hgcm, hgcmma, hgmata) = self._coef
        ctl = self._ctl
        hm, ts, zo, zi, i, tc, tr, en, meas, v, iref = row
        stuck, open_, heater_ok = self._stuck[j], self._open[j], self._heater_ok[j]
        for _ in range(self._nsub):
            # metal temperature and melt fraction from the enthalpy
            f = hm * inv_hl
            f = 0.0 if f < 0.0 else 1.0 if f > 1.0 else f
            tm = hm * inv_cm + f * t_off + t_sol
            # thermistor: lag, reading clipped to the range (in °C, the linear map's image)
            ts += a_s * (tm - ts)
            meas = lo if ts < lo else hi if ts > hi else ts
            if stuck:
                meas = self._frozen[j]
            if open_:
                meas = lo
            r_c = r_c0 + r_c1 * tc
            zo, zi, i, v, iref = heater_substep(ctl, sp, meas, zo, zi, i, r_c, heater_ok)
            en += h * v * i
            # thermal nodes: coil and rod implicit, metal enthalpy explicit (energy is conserved:
            # the metal gains exactly what the coil gives it)
            tc = c_tc * tc + c_p * (r_c * i * i) + c_tm * tm + c_tr * tr
            tr = r_tr * tr + r_tc * tc
            hm += hgcm * tc - hgcmma * tm + hgmata
        return [hm, ts, zo, zi, i, tc, tr, en, meas, v, iref]

    def time_to_state(self, target: str, segment: int, max_s: float = 600.0,
                      dt_s: float = 0.25) -> float:
        """Time until one segment is fully soft or fully rigid, simulating a copy forward.

        The segment's set-point becomes the soft (or rigid) one; the other segment keeps its last
        set-point. This object is not changed.

        Parameters
        ----------
        target : {"soft", "rigid"}
        segment : {0, 1}
        max_s : float
            Give up after this much simulated time (s), > 0.
        dt_s : float
            Prediction step (s); the crossing is interpolated within the step. The default
            0.25 s predicts the nominal times within ~0.1 s, in ~10 ms of wall time per 100 s.

        Returns
        -------
        float
            Seconds from now; 0.0 if the segment is already in that state, ``math.inf`` if it is
            not reached within ``max_s`` (e.g. an open heater).

        Raises
        ------
        InputError
            For an unknown target, a segment other than 0/1, or a non-positive ``max_s`` or
            ``dt_s``.
        """
        if target not in _TARGETS:
            raise InputError(f"target must be 'soft' or 'rigid', got {target!r}")
        j = _check_segment(segment)
        for name, value in (("max_s", max_s), ("dt_s", dt_s)):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) or not (
                    0.0 < float(value) < math.inf):
                raise InputError(f"{name} must be finite and > 0, got {value!r}")
        if self.stiffness[j] == target:
            return 0.0
        th = self._robot.thermal
        sim = self.copy()
        sp = sim._setpoint.copy()
        sp[j] = th.soft_setpoint_c if target == "soft" else th.rigid_setpoint_c
        return _run_until(sim, sp, j, target, float(max_s), float(dt_s))


def time_until(sim: Any, setpoints_c: np.ndarray,
               done: Callable[[Any], bool], dt_s: float, max_s: float) -> float:
    """Run the thermal model until a state: step ``sim`` in place with fixed set-points until
    ``done(sim)`` holds.

    Parameters
    ----------
    sim : FibreThermal or NodalFibreThermal
        The model to step (changed in place; pass a copy to keep the original).
    setpoints_c : ndarray, shape (2,)
        Each segment's temperature set-point, held throughout.
    done : callable
        ``done(sim) -> bool``, asked before every step.
    dt_s : float
        Step (s).
    max_s : float
        No step is taken once this much time has passed.

    Returns
    -------
    float
        The time taken (s), a whole number of steps; 0.0 if ``done`` already holds and
        ``math.inf`` if it does not within ``max_s``.
    """
    t = 0.0
    while not done(sim):
        if t >= max_s:
            return math.inf
        sim.step(setpoints_c, dt_s)
        t += dt_s
    return t


def _run_until(sim: FibreThermal, sp: np.ndarray, j: int, target: str, max_s: float,
               dt_s: float) -> float:
    """Step ``sim`` (at least once) until segment ``j`` reaches ``target``; the crossing time,
    interpolated within the step on the segment's enthalpy."""
    h_liq = sim._k.liquid_enthalpy_j
    goal = (1.0 - MELT_EPS) * h_liq if target == "soft" else MELT_EPS * h_liq
    soft = target == "soft"
    track = {"stepped": False, "prev": float(sim._x[j, _H]), "t": 0.0, "crossing": math.inf}

    def crossed(s: FibreThermal) -> bool:
        if not track["stepped"]:
            track["stepped"] = True
            return False
        now = float(s._x[j, _H])
        prev = track["prev"]
        if (now >= goal) if soft else (now <= goal):
            frac = (goal - prev) / (now - prev) if now != prev else 1.0
            track["crossing"] = track["t"] + dt_s * min(max(frac, 0.0), 1.0)
            return True
        track["prev"] = now
        track["t"] += dt_s
        return False

    if math.isinf(time_until(sim, sp, crossed, dt_s, max_s)):
        return math.inf
    return float(track["crossing"])


@functools.lru_cache(maxsize=64)
def _transition_times(robot: Robot, start_c: float) -> tuple[float, float]:
    th = robot.thermal
    limit = 20.0 * max(th.melt_time_s, th.solidify_time_s)
    sim = FibreThermal(robot, initial_c=start_c)
    melt = _run_until(sim, np.full(2, th.soft_setpoint_c), 0, "soft", limit, CONTROL_PERIOD_S)
    sim = FibreThermal(robot, initial_c=th.soft_setpoint_c)
    sol = _run_until(sim, np.full(2, th.rigid_setpoint_c), 0, "rigid", limit, CONTROL_PERIOD_S)
    return melt, sol


def transition_times(robot: Robot, start_c: float = 22.0) -> dict[str, float]:
    """Nominal times to melt and to solidify a segment, by simulating the model.

    Melting: from a segment at ``start_c`` throughout (solid below the solidus; in the mushy
    range, partly molten), with the soft set-point, until its melt fraction reaches
    ``1 - MELT_EPS``. Solidifying: from a fully molten segment at the soft set-point temperature
    throughout, with the rigid set-point, until the fraction is ``MELT_EPS`` or less. Both are
    stepped at :data:`CONTROL_PERIOD_S`, the crossing interpolated within the step, with the
    controller starting idle. Cached per (robot, start_c).

    Parameters
    ----------
    robot : Robot
    start_c : float
        Initial temperature (°C), above ``thermistor_min_c`` (at the bottom of the range the
        reading cannot be told from an open thermistor, and the heater stays off) and below the
        melting point (liquidus).

    Returns
    -------
    dict
        ``{"melt_s": float, "solidify_s": float}``; ``math.inf`` where the state is not reached
        within 20 times the paper's figure.

    Raises
    ------
    InputError
        For a non-finite ``start_c`` or one outside (thermistor_min_c, melting_point_c).
    """
    th = robot.thermal
    if isinstance(start_c, bool) or not isinstance(start_c, (int, float, np.number)):
        raise InputError(f"start_c must be a number, got {type(start_c).__name__}")
    s = float(start_c)
    if not (th.thermistor_min_c < s < th.melting_point_c):
        raise InputError(f"start_c must be above {th.thermistor_min_c:g} C (the bottom of the "
                         f"thermistor range) and below the melting point {th.melting_point_c:g} C, "
                         f"got {start_c!r}")
    melt, sol = _transition_times(robot, s)
    return {"melt_s": melt, "solidify_s": sol}


# -------------------------------------------------------------------- linearised loops


