"""The true plant's segments: the lumped thermal model split into axial sections.

The controllers keep :class:`~twosr_mpc.model.thermal.FibreThermal`, one lump per segment, as
their model; the simulated robot is this: each segment of length ``l`` cut into
``n = robot.segment_nodes.sections`` equal sections along its length, so that its alloy melts
and solidifies unevenly, and the thermistor sees one section only.

Model (per segment; per section ``i = 1..n`` the lumped model's three nodes)
----------------------------------------------------------------------------

Each section has the lumped model's coil, metal enthalpy and rod nodes (equations in
:mod:`twosr_mpc.model.thermal`) with every heat capacity, conductance and the latent heat
divided by ``n``, and ``1 / n`` of the coil, ``R_c,i(T_c,i) = R_c,ref / n (1 + alpha
(T_c,i - T_ref))`` (a hotter section heats more). The coil is one series circuit: one current
``I`` through ``R = sum_i R_c,i + R_leads``. The metal sections are joined by axial conduction
and lose heat to the ambient ``T_a``::

    C_c/n dT_c,i/dt = R_c,i I^2 - G_cm/n (T_c,i - T_m,i) - G_cr/n (T_c,i - T_r,i)
    dH_i/dt         = G_cm/n (T_c,i - T_m,i) - G_s/n (T_m,i - T_a) - [i end] G_e (T_m,i - T_a)
                      + G_ax (T_m,i-1 - T_m,i) + G_ax (T_m,i+1 - T_m,i)
    C_r/n dT_r,i/dt = G_cr/n (T_c,i - T_r,i)

with ``H_liq,i = H_liq / n`` in the melt model, the side loss ``G_s`` (``side_conductance_w_k``:
the tube's surface to the room), the end-link conductance ``G_e`` (``end_link_conductance_w_k``,
sections 1 and n only, each into the plastic link it joins; a single section has both ends) and
the axial conductance between neighbours ``G_ax = k A / (l / n)``, A the alloy's annulus between
the rod and the tube times ``alloy_fill_fraction``, k ``metal_conductivity_w_m_k`` (the silicone
tube and rod would add < 1 % and are left out; so is conduction along the coil's 0.1 mm wire and
along the rod). The alloy's mass, so its sensible and latent heat, is ``alloy_fill_fraction`` of
the lumped model's full annulus (:func:`nodal_constants`). The ends lose more than the middle,
so they melt last and solidify first.

The thermistor sits in section ``thermistor_section`` (1-based) and reads that section's metal
through the lumped model's lag and range clipping; the cascaded PI loop of each segment, with
the gains of ``robot.thermal``, runs on that reading. Faults as in FibreThermal.

Integration: the lumped model's scheme (substeps no longer than ``max_substep_s``, the coil and
rod of each section implicit, the enthalpies explicit, the axial flows explicit and antisymmetric,
so the discrete heat flows balance exactly; ``[segment_nodes]`` validation keeps the explicit
metal nodes well inside their stability limit). With one section, no end-link conductance,
``side_conductance_w_k`` equal to ``metal_ambient_conductance_w_k`` and ``alloy_fill_fraction``
1, it reproduces FibreThermal to the last bit (tests/test_thermal_nodes.py asserts 1e-9). The
state is held in Python lists and advanced by a scalar kernel, as in FibreThermal; at 5 sections
a step costs 2-2.5 times the lumped model's (``benchmarks/thermal_nodes_speed.py``).
"""

from __future__ import annotations

import copy as _copy
import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from twosr_mpc.config.params import CONTROL_PERIOD_S, Robot
from twosr_mpc.errors import InputError
from twosr_mpc.model.thermal import (
    FAULTS,
    MELT_EPS,
    _check_segment,
    _per_segment,
    check_setpoints,
    heater_coefficients,
    heater_substep,
    node_coefficients,
    segment_constants,
    substep_count,
    thermistor_voltage_v,
)

__all__ = ["NodalConstants", "nodal_constants", "NodalFibreThermal", "nodal_transition_times",
           "section_transition_times"]

# per-segment scalar state: a list of these
_TS, _ZO, _ZI, _I, _EN, _MEAS, _V, _IREF = range(8)


@dataclass(frozen=True)
class NodalConstants:
    """Quantities of one whole nodal segment (a section has ``1 / sections`` of each but the
    axial conductance).

    Attributes
    ----------
    metal_heat_capacity_j_k : float
        Sensible heat capacity of the metal nodes: ``alloy_fill_fraction`` of the lumped
        model's alloy, and the whole silicone tube.
    latent_heat_j : float
        Latent heat of the alloy charge (``alloy_fill_fraction`` of the lumped model's).
    liquid_enthalpy_j : float
        Enthalpy at the liquidus, from solid at the solidus.
    coil_heat_capacity_j_k, rod_heat_capacity_j_k, coil_rod_conductance_w_k : float
    lead_resistance_ohm : float
        As the lumped model's (:func:`twosr_mpc.model.thermal.segment_constants`).
    axial_conductance_w_k : float
        Between two neighbouring sections' metal (``SegmentNodes.axial_conductance_w_k``).
    """

    metal_heat_capacity_j_k: float
    latent_heat_j: float
    liquid_enthalpy_j: float
    coil_heat_capacity_j_k: float
    rod_heat_capacity_j_k: float
    coil_rod_conductance_w_k: float
    lead_resistance_ohm: float
    axial_conductance_w_k: float


@functools.lru_cache(maxsize=64)
def nodal_constants(robot: Robot) -> NodalConstants:
    """Heat capacities, latent heat and axial conductance of one nodal segment of ``robot``.

    Parameters
    ----------
    robot : Robot

    Returns
    -------
    NodalConstants
    """
    th = robot.thermal
    nodes = robot.segment_nodes
    k = segment_constants(robot)
    fill = nodes.alloy_fill_fraction
    c_m = k.metal_heat_capacity_j_k - (1.0 - fill) * k.metal_mass_kg * th.metal_specific_heat_j_kg_k
    latent = fill * k.latent_heat_j
    return NodalConstants(
        metal_heat_capacity_j_k=c_m,
        latent_heat_j=latent,
        liquid_enthalpy_j=c_m * (th.melting_point_c - th.solidus_c) + latent,
        coil_heat_capacity_j_k=k.coil_heat_capacity_j_k,
        rod_heat_capacity_j_k=k.rod_heat_capacity_j_k,
        coil_rod_conductance_w_k=k.coil_rod_conductance_w_k,
        lead_resistance_ohm=k.lead_resistance_ohm,
        axial_conductance_w_k=nodes.axial_conductance_w_k(th, robot.geometry.segment_length_m),
    )


class NodalFibreThermal:
    """Both segments of the true plant, each split into axial sections.

    The public interface is FibreThermal's (the read-only properties give arrays of shape (2,),
    one value per segment), with the per-section views ``section_temperature_c`` and
    ``section_melt_fraction`` (shape (2, n)).

    Parameters
    ----------
    robot : Robot
        Its ``[thermal]`` section gives each section's materials, heater and controller, its
        ``[segment_nodes]`` the sections, the thermistor's section and the extra losses.
    initial_c : float or array_like of 2 floats, optional
        Initial temperature of every node of each segment (°C), uniform along it; default the
        ambient. In the mushy range the alloy is partly molten (linearly, as in FibreThermal).

    Raises
    ------
    InputError
        For a malformed or non-finite initial temperature, or one outside the thermistor's range.

    Notes
    -----
    The controller starts idle (no current, integrators at zero); the last set-points are the
    rigid ones until :meth:`step` is called. The enthalpies are held scaled by ``n`` (what the
    whole segment would hold at that section's state), so that each section's melt model has the
    lumped model's constants.
    """

    def __init__(self, robot: Robot, initial_c: Any = None) -> None:
        self._robot = robot
        th = robot.thermal
        nodes = robot.segment_nodes
        k = nodal_constants(robot)
        self._k = k
        self._n = n = nodes.sections
        self._sensor = nodes.thermistor_section - 1
        if initial_c is None:
            temp = np.full(2, th.ambient_c)
        else:
            temp = _per_segment(initial_c, "initial_c")
        if np.any(temp < th.thermistor_min_c) or np.any(temp > th.thermistor_max_c):
            raise InputError(f"initial_c must be within the thermistor range "
                             f"[{th.thermistor_min_c:g}, {th.thermistor_max_c:g}] C, "
                             f"got {temp.tolist()}")
        t_sol, t_liq = th.solidus_c, th.melting_point_c
        c_m, h_liq = k.metal_heat_capacity_j_k, k.liquid_enthalpy_j
        f_eq = np.clip((temp - t_sol) / (t_liq - t_sol), 0.0, 1.0)
        e0 = np.where(temp <= t_sol, c_m * (temp - t_sol),
                      np.where(temp >= t_liq, h_liq + c_m * (temp - t_liq), f_eq * h_liq))
        self._e = [[float(e)] * n for e in e0]
        self._tc = [[float(t)] * n for t in temp]
        self._tr = [[float(t)] * n for t in temp]
        self._s = [[float(t), 0.0, 0.0, 0.0, 0.0, float(t), 0.0, 0.0] for t in temp]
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
        self._loss: tuple[list[float], list[float]] = ([], [])
        self._t = 0.0

    @classmethod
    def from_state(cls, robot: Robot, metal_c: Any, coil_c: Any, rod_c: Any) -> NodalFibreThermal:
        """A model whose sections' alloy is at ``metal_c`` (as the constructor's ``initial_c``)
        and whose coils and rods are at ``coil_c`` and ``rod_c`` (per segment, the same in every
        section), its controller idle; e.g. the hottest state a bound must allow for.

        Raises
        ------
        InputError
            For values that are not finite numbers of shape () or (2,), or an alloy temperature
            outside the thermistor range.
        """
        sim = cls(robot, initial_c=metal_c)
        coil = _per_segment(coil_c, "coil_c")
        rod = _per_segment(rod_c, "rod_c")
        n = sim._n
        sim._tc = [[float(t)] * n for t in coil]
        sim._tr = [[float(t)] * n for t in rod]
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
    def sections(self) -> int:
        """Number of axial sections of each segment."""
        return self._n

    def _metal_c(self, e: np.ndarray) -> np.ndarray:
        th = self._robot.thermal
        h_liq = self._k.liquid_enthalpy_j
        f = np.clip(e / h_liq, 0.0, 1.0)
        return (th.solidus_c + (th.melting_point_c - th.solidus_c) * f
                + (e - h_liq * f) / self._k.metal_heat_capacity_j_k)

    @property
    def section_temperature_c(self) -> np.ndarray:
        """True metal temperature of every section (°C), shape (2, n); column 0 is section 1."""
        return self._metal_c(np.array(self._e))

    @property
    def section_melt_fraction(self) -> np.ndarray:
        """Molten fraction of every section's metal, in [0, 1], shape (2, n)."""
        return np.clip(np.array(self._e) / self._k.liquid_enthalpy_j, 0.0, 1.0)

    @property
    def section_coil_temperature_c(self) -> np.ndarray:
        """Coil temperature of every section (°C), shape (2, n)."""
        return np.array(self._tc)

    @property
    def section_rod_temperature_c(self) -> np.ndarray:
        """Silicone rod temperature of every section (°C), shape (2, n)."""
        return np.array(self._tr)

    @property
    def temperature_c(self) -> np.ndarray:
        """True metal temperature of each segment's thermistor section (°C), shape (2,)."""
        j = self._sensor
        return self._metal_c(np.array([self._e[0][j], self._e[1][j]]))

    @property
    def melt_fraction(self) -> np.ndarray:
        """Molten fraction of each segment's metal (the mean over its sections), shape (2,)."""
        return self.section_melt_fraction.mean(axis=1)

    @property
    def min_melt_fraction(self) -> np.ndarray:
        """Molten fraction of each segment's least molten section, shape (2,)."""
        return self.section_melt_fraction.min(axis=1)

    @property
    def max_melt_fraction(self) -> np.ndarray:
        """Molten fraction of each segment's most molten section, shape (2,)."""
        return self.section_melt_fraction.max(axis=1)

    @property
    def stiffness(self) -> tuple[str, str]:
        """Per segment ``"soft"`` (every section fully molten), ``"rigid"`` (every section fully
        solid) or ``"transitioning"``."""
        h_liq = self._k.liquid_enthalpy_j
        soft, rigid = (1.0 - MELT_EPS) * h_liq, MELT_EPS * h_liq
        out = []
        for es in self._e:
            out.append("soft" if min(es) >= soft else "rigid" if max(es) <= rigid
                       else "transitioning")
        return (out[0], out[1])

    @property
    def coil_temperature_c(self) -> np.ndarray:
        """Heater coil temperature of each segment's hottest section (°C), shape (2,)."""
        return np.array([max(self._tc[0]), max(self._tc[1])])

    def _column(self, index: int) -> np.ndarray:
        return np.array([self._s[0][index], self._s[1][index]])

    @property
    def measured_c(self) -> np.ndarray:
        """Temperature the controller sees: the thermistor reading converted back to °C (clipped
        to the thermistor range), shape (2,)."""
        return self._column(_MEAS)

    @property
    def thermistor_v(self) -> np.ndarray:
        """Thermistor channel reading (V), within [thermistor_min_v, thermistor_max_v]."""
        return thermistor_voltage_v(self._robot, self._column(_MEAS))

    @property
    def sensor_fault(self) -> tuple[bool, bool]:
        """Per segment: the reading is at or beyond an end of the thermistor range."""
        th = self._robot.thermal
        lo, hi = th.thermistor_min_c, th.thermistor_max_c
        m0, m1 = self._s[0][_MEAS], self._s[1][_MEAS]
        return (not lo < m0 < hi, not lo < m1 < hi)

    @property
    def heater_current_a(self) -> np.ndarray:
        """Heater current (A), shape (2,)."""
        return self._column(_I)

    @property
    def heater_voltage_v(self) -> np.ndarray:
        """PWM (average) voltage applied to the heater circuit (V), shape (2,)."""
        return self._column(_V)

    @property
    def current_setpoint_a(self) -> np.ndarray:
        """Current set-point that the outer loop gives the inner loop (A), shape (2,)."""
        return self._column(_IREF)

    @property
    def heater_energy_j(self) -> np.ndarray:
        """Electrical energy delivered to each heater circuit so far, the integral of V I (J)."""
        return self._column(_EN)

    @property
    def stored_heat_j(self) -> np.ndarray:
        """Heat held by each segment's nodes (J), shape (2,): the coils' and rods' ``C T`` and
        the metal's enthalpy (zero for solid metal at the solidus), summed over the sections."""
        k = self._k
        n = self._n
        out = [(k.coil_heat_capacity_j_k * sum(self._tc[j])
                + k.rod_heat_capacity_j_k * sum(self._tr[j]) + sum(self._e[j])) / n
               for j in (0, 1)]
        return np.array(out)

    @property
    def setpoint_c(self) -> np.ndarray:
        """The set-points of the last :meth:`step` (initially the rigid ones), shape (2,)."""
        return self._setpoint.copy()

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
            As :meth:`twosr_mpc.model.thermal.FibreThermal.inject`: ``thermistor_open`` pins
            the reading at the bottom of the range, ``thermistor_stuck`` freezes it,
            ``heater_open`` stops the current whatever the voltage.

        Raises
        ------
        InputError
            For an unknown fault or a segment other than 0 or 1.
        """
        j = _check_segment(segment)
        if fault not in FAULTS:
            raise InputError(f"unknown fault {fault!r}: choose one of {', '.join(FAULTS)}")
        if fault == "thermistor_stuck" and not self._stuck[j]:
            self._frozen[j] = self._s[j][_MEAS]
            self._stuck[j] = True
        elif fault == "thermistor_open":
            self._open[j] = True
            self._s[j][_MEAS] = self._robot.thermal.thermistor_min_c
        elif fault == "heater_open":
            self._heater_ok[j] = False
            self._s[j][_I] = 0.0
        self._faults[j].add(fault)

    def clear_faults(self, segment: int | None = None) -> None:
        """Repair one segment (or both with ``None``); the reading follows the sensor again
        from the next step."""
        for j in (0, 1) if segment is None else (_check_segment(segment),):
            self._stuck[j] = self._open[j] = False
            self._heater_ok[j] = True
            self._faults[j].clear()

    # ---------------------------------------------------------------- simulation

    def copy(self) -> NodalFibreThermal:
        """An independent copy (state, controller and faults)."""
        new = _copy.copy(self)
        new._e = [list(r) for r in self._e]
        new._tc = [list(r) for r in self._tc]
        new._tr = [list(r) for r in self._tr]
        new._s = [list(r) for r in self._s]
        new._setpoint = self._setpoint.copy()
        new._stuck, new._open = list(self._stuck), list(self._open)
        new._heater_ok, new._frozen = list(self._heater_ok), list(self._frozen)
        new._faults = [set(s) for s in self._faults]
        return new

    def _coefficients(self, h: float) -> tuple[float, ...]:
        """Constants of one substep of length ``h`` (see :meth:`_advance`).

        Every capacity and conductance of a section is the lump's over n, so the coil and rod
        coefficients are the lumped model's (:func:`~twosr_mpc.model.thermal.node_coefficients`);
        with the enthalpies scaled by n, so are the metal's, and the axial term is ``n h G_ax``
        (the losses are in :meth:`_losses`).
        """
        n = self._n
        return node_coefficients(self._robot, self._k, h) + (
            h * self._robot.thermal.coil_metal_conductance_w_k,
            n * h * self._k.axial_conductance_w_k, 1.0 / n)

    def _losses(self, h: float) -> tuple[list[float], list[float]]:
        """Per section, the enthalpy update's ``h (G_cm + G_loss)`` and ``h G_loss T_a`` (scaled
        by n as the enthalpies are): the side loss, and at the two ends the end link too."""
        th = self._robot.thermal
        nodes = self._robot.segment_nodes
        n = self._n
        g_cm, g_side = th.coil_metal_conductance_w_k, nodes.side_conductance_w_k
        hgl, hga = h * (g_cm + g_side), h * g_side * th.ambient_c
        hend, hend_ta = n * h * nodes.end_link_conductance_w_k, (
            n * h * nodes.end_link_conductance_w_k * th.ambient_c)
        ends = [2 if n == 1 else 1 if s in (0, n - 1) else 0 for s in range(n)]
        return ([hgl + m * hend for m in ends], [hga + m * hend_ta for m in ends])

    def step(self, setpoints_c: Any, dt_s: float) -> None:
        """Advance both segments by ``dt_s`` with the given temperature set-points.

        Parameters
        ----------
        setpoints_c : array_like, shape (2,)
            Set-point of each segment's temperature loop (°C), within the thermistor range.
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
            self._loss = self._losses(h)
            self._nsub = n
            self._last_dt = key
        self._setpoint = sp
        self._advance(a, 0)
        self._advance(b, 1)
        self._t += float(dt_s)

    def _advance(self, sp: float, j: int) -> None:
        """One segment over ``self._nsub`` substeps, in place: the model's equations, in scalars
        (the lumped model's kernel with a loop over the sections)."""
        (inv_hl, t_sol, inv_cm, t_off, a_s, lo, hi, r_c0, r_c1, h, c_tc, c_p, c_tm, c_tr, r_tr,
         r_tc, hgcm, hax, inv_n) = self._coef
        ctl = self._ctl
        ts, zo, zi, i, en, meas, v, iref = self._s[j]
        es, tcs, trs = self._e[j], self._tc[j], self._tr[j]
        stuck, open_, heater_ok = self._stuck[j], self._open[j], self._heater_ok[j]
        frozen = self._frozen[j]
        k = self._sensor
        hl, ha = self._loss
        for _ in range(self._nsub):
            # metal temperature of every section from its enthalpy
            tms = [e * inv_cm + (0.0 if (f := e * inv_hl) < 0.0 else 1.0 if f > 1.0 else f)
                   * t_off + t_sol for e in es]
            # thermistor in one section: lag, reading clipped to the range
            ts += a_s * (tms[k] - ts)
            meas = lo if ts < lo else hi if ts > hi else ts
            if stuck:
                meas = frozen
            if open_:
                meas = lo
            # the heater loop: the series coil's resistance is set by the sections' mean
            # temperature
            zo, zi, i, v, iref = heater_substep(ctl, sp, meas, zo, zi, i,
                                                r_c0 + r_c1 * (sum(tcs) * inv_n), heater_ok)
            en += h * v * i
            # thermal nodes of every section: coil and rod implicit, enthalpy explicit (loss to
            # the room, and at the ends into the links, in hl / ha) with the axial flows qi from
            # the next section into this one and qo from this one into the previous: what one
            # section gains its neighbour loses
            new_e, new_tc, new_tr = [], [], []
            qo = 0.0  # flow from this section into the previous one (none from the first)
            for e, tco, tr, tm, gl, ga, tn in zip(es, tcs, trs, tms, hl, ha, tms[1:] + [None],
                                                  strict=True):
                tc = c_tc * tco + c_p * ((r_c0 + r_c1 * tco) * i * i) + c_tm * tm + c_tr * tr
                new_tc.append(tc)
                new_tr.append(r_tr * tr + r_tc * tc)
                qi = 0.0 if tn is None else hax * (tn - tm)
                new_e.append(e + (hgcm * tc - gl * tm + ga) + (qi - qo))
                qo = qi
            es, tcs, trs = new_e, new_tc, new_tr
        self._s[j] = [ts, zo, zi, i, en, meas, v, iref]
        self._e[j], self._tc[j], self._tr[j] = es, tcs, trs


# -------------------------------------------------------------------- nominal transitions


def _check_start(robot: Robot, start_c: Any) -> float:
    th = robot.thermal
    if isinstance(start_c, bool) or not isinstance(start_c, (int, float, np.number)):
        raise InputError(f"start_c must be a number, got {type(start_c).__name__}")
    s = float(start_c)
    if not (th.thermistor_min_c < s < th.melting_point_c):
        raise InputError(f"start_c must be above {th.thermistor_min_c:g} C (the bottom of the "
                         f"thermistor range) and below the melting point {th.melting_point_c:g} C, "
                         f"got {start_c!r}")
    return s


def _crossing(prev: float, now: float, goal: float, t_prev: float, dt_s: float) -> float:
    """Time at which a quantity going from ``prev`` to ``now`` over a step passes ``goal``."""
    frac = (goal - prev) / (now - prev) if now != prev else 1.0
    return t_prev + dt_s * min(max(frac, 0.0), 1.0)


def _transition(robot: Robot, start_c: float, soft: bool) -> dict[str, Any]:
    """Melt (``soft``) or solidify one nominal segment; the crossing times of every section, of
    all of them together and of the thermistor's reading (see section_transition_times)."""
    th = robot.thermal
    h_liq = nodal_constants(robot).liquid_enthalpy_j
    limit_s = 20.0 * max(th.melt_time_s, th.solidify_time_s)
    dt_s = CONTROL_PERIOD_S
    sim = NodalFibreThermal(robot, initial_c=start_c)
    sp = np.full(2, th.soft_setpoint_c if soft else th.rigid_setpoint_c)
    goal = (1.0 - MELT_EPS) * h_liq if soft else MELT_EPS * h_liq
    reading_goal = th.melting_point_c if soft else th.solidus_c
    sign = 1.0 if soft else -1.0
    worst = min if soft else max
    n = sim.sections
    each = [math.inf] * n
    reading = every = math.inf
    t = 0.0
    prev_e, prev_m = list(sim._e[0]), sim._s[0][_MEAS]
    while t < limit_s and (math.isinf(every) or math.isinf(reading)):
        sim.step(sp, dt_s)
        es, meas = sim._e[0], sim._s[0][_MEAS]
        for s in range(n):
            if math.isinf(each[s]) and sign * (es[s] - goal) >= 0.0:
                each[s] = _crossing(prev_e[s], es[s], goal, t, dt_s)
        if math.isinf(reading) and sign * (meas - reading_goal) >= 0.0:
            reading = _crossing(prev_m, meas, reading_goal, t, dt_s)
        if math.isinf(every) and sign * (worst(es) - goal) >= 0.0:
            every = _crossing(worst(prev_e), worst(es), goal, t, dt_s)
        prev_e, prev_m = list(es), meas
        t += dt_s
    return {"all_s": float(every), "sections_s": [float(x) for x in each],
            "reading_s": float(reading)}


@functools.lru_cache(maxsize=64)
def _section_times(robot: Robot, start_c: float) -> tuple[dict[str, Any], dict[str, Any]]:
    melt = _transition(robot, start_c, soft=True)
    sol = _transition(robot, robot.thermal.soft_setpoint_c, soft=False)
    return melt, sol


def section_transition_times(robot: Robot, start_c: float = 22.0) -> dict[str, Any]:
    """The nominal nodal segment's melt and solidification, section by section.

    The runs of :func:`nodal_transition_times`, with more of what they show.

    Parameters
    ----------
    robot : Robot
    start_c : float
        Initial temperature of the melt (°C), in (thermistor_min_c, melting_point_c).

    Returns
    -------
    dict
        ``melt_s`` and ``solidify_s`` (every section), ``melt_sections_s`` and
        ``solidify_sections_s`` (lists of n, section 1 first: when each section first became
        fully molten / solid), and ``reading_liquidus_s`` / ``reading_solidus_s``: when the
        thermistor's reading first reached the liquidus while melting / fell to the solidus
        while solidifying; ``math.inf`` for what does not happen within 20 times the paper's
        figure.

    Raises
    ------
    InputError
        For a non-finite ``start_c`` or one outside (thermistor_min_c, melting_point_c).
    """
    s = _check_start(robot, start_c)
    melt, sol = _section_times(robot, s)
    return {"melt_s": melt["all_s"], "solidify_s": sol["all_s"],
            "melt_sections_s": list(melt["sections_s"]),
            "solidify_sections_s": list(sol["sections_s"]),
            "reading_liquidus_s": melt["reading_s"], "reading_solidus_s": sol["reading_s"]}


def nodal_transition_times(robot: Robot, start_c: float = 22.0) -> dict[str, float]:
    """Nominal times to melt and to solidify a nodal segment, by simulating it.

    The definitions of :func:`twosr_mpc.model.thermal.transition_times`, for every section:
    melting from ``start_c`` throughout with the soft set-point until every section's melt
    fraction is at least ``1 - MELT_EPS``; solidifying from fully molten at the soft set-point
    temperature with the rigid set-point until every section's is at most ``MELT_EPS``. Stepped
    at :data:`CONTROL_PERIOD_S`, the crossing interpolated within the step (on the least molten,
    or most molten, section), the controller starting idle. Cached per (robot, start_c).

    Parameters
    ----------
    robot : Robot
    start_c : float
        Initial temperature (°C), in (thermistor_min_c, melting_point_c).

    Returns
    -------
    dict
        ``{"melt_s": float, "solidify_s": float}``; ``math.inf`` where the state is not reached
        within 20 times the paper's figure (e.g. ends that the held set-point cannot melt).

    Raises
    ------
    InputError
        For a non-finite ``start_c`` or one outside (thermistor_min_c, melting_point_c).
    """
    s = _check_start(robot, start_c)
    melt, sol = _section_times(robot, s)
    return {"melt_s": melt["all_s"], "solidify_s": sol["all_s"]}
