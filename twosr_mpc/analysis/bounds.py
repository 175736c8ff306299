"""A lower bound on the task time that no planner running through the thermal plant can beat.

:func:`task_time_lower_bound` combines two limits of the plant
(:class:`~twosr_mpc.plants.thermal.ThermalPlant`):
the segments' thermal model (:mod:`twosr_mpc.model.thermal`) with its current-limited heater, and
the
wheel motors' speed limit. Planners differ only in the commands they send, so a time that follows
from the plant alone bounds every planner (the greedy baseline, the MPC, or an oracle).

Assumptions (those of the default plant): no wheel slip (``slip_sigma = 0``; with slip the wheels
can momentarily exceed their limit), the robot starts at rest with both segments rigid at the
ambient temperature (as :meth:`ThermalPlant.reset` does), and the plant runs at the control period
:data:`twosr_mpc.config.params.CONTROL_PERIOD_S` (the bound's thermal part is computed at that
step). The thermal part is computed with the plant's segment model, ``segments``: ``"nodal"``
(the default plant's, :mod:`twosr_mpc.model.thermal_nodes`: a segment is molten only when every
section is, solid only when every section is) or ``"lumped"``; the arguments below hold for
either, node by node.

Derivation (proof sketch)
-------------------------

**What the plant allows.** A segment's curvature changes only in a step that starts with that
segment fully molten and the other fully solid or fully molten too (the plant moves nothing while
any segment is part-molten, :func:`~twosr_mpc.model.modes.motion_mode`). The task is complete
only at a sample where both segments are fully solid and q is within tolerance. The pose (x, y, phi)
changes only while both segments are fully solid (rigid driving, the shape fixed) or while one or
both are fully molten (Case 2/3 swings of the body). Wheel speeds never exceed ``omega_max``
(the allocation QP and its fall-back keep ``|omega_i| <= omega_max`` exactly).

**Thermal part, per segment j.** Call segment j *to reshape* when
``|kappa_target_j - kappa_start_j| > tol_kappa``. Then it must (1) become fully molten, (2) stay
fully molten for at least ``b_j`` seconds of steps, and (3) be fully solid again at the end.

* (1) The heater current is at most ``max_current_a`` (the outer loop's saturation; the inner
  loop is first order with no overshoot). The segment is a cooperative thermal network (coil,
  metal, rod, the room as the only sink) whose heat input ``R_c(T_c) I^2`` grows with the current
  and with the coil's temperature, so by the comparison principle no current history makes any
  node hotter, at any time, than the history with the current at its limit throughout. With the
  soft set-point from t = 0 the controller's current is at its limit (after the driver's ~20 ms
  rise) until the alloy is fully molten: that trajectory melts first, at ``melt_s`` (100.02 s for
  the prototype's nodal segment, 100.0 s lumped).
* (2) In one step the curvature moves by at most ``kappa_dot_max * dt``: ``|kappa_dot_j| <= sum
  over the mode's two soft inputs |J[3 + j, c]| * rho_w * omega_max`` (each LU's speed is ``rho_w``
  times a wheel speed). Exact model: ``|J[3 + j, c]| = 1 / max(|lever_c|, singular_lever_m2)``; the
  minimum of ``|lever_c|`` (:func:`bend_levers`) over both curvatures is taken on a fine grid that
  extends past the curvature limit (RK4 stages, Case 3 entered beyond pi / l), less the largest
  change between neighbouring grid points (a first-order margin: for levers as smooth as these, a
  dip between grid points is of second order in the spacing), and never below the plant's own
  ``singular_lever_m2``. The two inputs of a mode act together (Case 1 + Case 2, or both Case 3
  columns), so their rates add: this is larger than ``omega_max rho_w / min |lever|`` and is the
  valid rate. Paper model: ``K_k`` grows with ``|kappa|``, so its maximum is at the largest
  curvature; ``K_I + K_II`` (one soft) or ``2 K_III`` (both soft). The curvature must travel at
  least ``d_j = |kappa_target_j - kappa_start_j| - tol_kappa``. From a start beyond ``pi / l``
  ``d_j`` is taken as the smaller of the direct distance and the distance from ``sign(kappa) pi /
  l`` (an earlier plant clipped such a curvature to the limit at once in Case 3; the plant now
  keeps it, so the smaller distance only makes the bound looser, never invalid). So ``b_j = d_j /
  kappa_dot_max_j`` (rounded up to whole steps).
* (3) From the last molten sample on, the alloy must solidify. At a molten sample the alloy is
  at or above its liquidus, and the coil and the rod (the heat source and its core, whose only
  sink is the alloy) are not colder than the liquidus: an assumption, held by every history tried
  (heat then cut, set-point toggling that holds the alloy just molten, PWM of random duty and
  period: coil and rod at least 62.16 °C at molten samples on the prototype; the tests check the
  coil). Current after that sample only delays the
  cooling, so by the comparison principle solidifying takes at least ``solidify_s`` = the time
  from the alloy just molten (every part at the liquidus) with every coil and rod at the liquidus
  and no current: 84.18 s for the prototype's nodal segment (84.26 s lumped). The last molten
  sample is no earlier than ``melt_s + (n_j - 1) dt`` (n_j molten steps, none before ``melt_s``), so
  ``T_j >= melt_s + (n_j - 1) dt + solidify_s - THERMAL_SLACK_S`` (the slack covers the driver's
  current rise at the start, ~0.03 s of full power, and rounding).

  Why not simply ``melt + b_j + (solidification after the first melt, 85.72 s lumped)``: (a) when
  the heater is cut at the first melt, the coil and the rod, ~2 K above the alloy, keep it molten
  for a further ~0.2 s while it already cools, so a short bend fits into the cooling; (b) for a long
  bend a planner need not hold the soft set-point (which heats the alloy to 65 °C and lengthens
  the cooling towards the 90 s from 65 °C): toggling the set-points keeps it just molten, and
  with 20 s to bend that completes 0.8 s sooner than heating-then-cutting. Either way that sum
  overshoots what a planner can reach, so it is no bound. For reference, the *single switch*
  (soft set-point from t = 0, rigid from the earliest step after which the segment will have
  been molten ``n_j`` steps, found by bisection) is reported as ``single_switch_s``: a time a
  planner can reach thermally, so the thermal optimum lies between ``T_j`` and it (189.54 s
  against 184.10 s for a short bend on the prototype's nodal segment, 185.68 s against 184.16 s
  lumped: when the nodal segment is first molten its middle is already well above the liquidus,
  which lengthens its cooling).

  The two segments have their own heaters, so their phases may overlap:
  ``T >= T_thermal = max_j T_j``.

**Two segments whose curvatures change differently.** A bend needs the other segment fully
solid (Cases 1 and 2) or fully molten too (Case 3), and a Case-3 bend keeps
``D = phi(kappa1) - phi(kappa2)`` (:mod:`twosr_mpc.model.case3`: in the exact model the two
curvature rows of the Jacobian are equal and ``phi`` is the identity, ``D = kappa1 - kappa2``; in
the paper's model ``phi`` is the integral of ``K_3(0) / K_3``), so D changes only in *single*
steps: one segment molten, the other fully solid. ``0 < phi' <= 1``, so a single step changes D
by at most ``max_j kappa_dot_max_j dt``, and a configuration within the tolerance of the target
has ``|D - D_target| <= 2 tol_kappa``. When ``|D_target - D_start| > 2 tol_kappa`` there are at
least ``n_D = ceil((|D_target - D_start| - 2 tol_kappa) / (max_j kappa_dot_max_j dt))`` single
steps. Let ``k*`` be the last one, with segment a molten and b fully solid.

* If b is molten at some sample after ``k*``: b goes from solid to molten. Let ``t0`` be its
  last solid sample before its first molten one, ``m``. At ``t0`` every part of b's alloy is at
  or below the solidus and every coil and rod at or below ``T_hi`` (assumption A2 below: while
  the segment is molten its coils may be hotter, but not at a solid sample); the
  current is never above its limit. The segment is a cooperative thermal network whose heat
  input grows with the current and the coil's temperature, so by the comparison principle (as in
  (1)) no history from any such state melts it sooner than the *envelope*: the alloy at the
  solidus, every coil and rod at ``T_hi``, the current at its limit throughout. So
  ``m - t0 >= R``, the envelope's melting time (:func:`remelt_time_lower_bound`: 53.3 s for the
  prototype's nodal segment, 54.0 s lumped; an energy balance alone, ``((1 - 2 MELT_EPS) H_liq -
  (C_c + C_r)(T_hi - T_liq)) / (R_c(T_hi) I_max^2 - G_ma (T_sol - T_a))``, gives 51.4 s for the
  lumped one, a check). Then b must solidify after its last molten sample:
  ``T >= k* + R + solidify_s``, with ``k* >= melt_s + (n_D - 1) dt``.
* Else b's reshaping is over by ``k*``: b was molten at some sample ``m < k*`` and solid at
  ``k*``, so ``k* >= melt_s + solidify_s``, and a, molten at ``k*``, solidifies after it:
  ``T >= melt_s + solidify_s + dt + solidify_s``.

So ``T >= T_differential = melt_s + min((n_D - 1) dt + R, solidify_s + dt) + solidify_s -
THERMAL_SLACK_S``: roughly melt + bend + remelt + solidify.

*When the first case cannot happen.* In the first case, unless b was also molten before ``k*``
(then b melted, solidified by ``k*``, melted again and solidified: ``T >= melt_s + solidify_s +
R + solidify_s``, no less than the second case), b has kept its start curvature up to ``k*``,
and D is constant after ``k*`` (no single step follows). So the shape just after step ``k*`` is
``kappa_b = kappa_b(start)`` with ``kappa_a`` in the *window* ``W_a``, where
``|D - D_target| <= 2 tol_kappa`` (:func:`hybrid_window`). Every sample of a task that is
reached is free of self-collision: the plant ends the task with ``"lu_collision"`` at the first
step from a free shape into a colliding one, and the start is free. So when every shape of
``W_a`` (with b at its start curvature) collides, a cannot be the segment molten at ``k*``; when
that holds for both segments, only the second case remains and ``T >= melt_s + solidify_s + dt
+ solidify_s - THERMAL_SLACK_S`` (:func:`hybrid_order_free`; uniform-028, -046 and -048 of the
uniform suite: the LUs overlap over the whole window, both ways). The window is checked on a
grid of :data:`HYBRID_GRID_STEP_PER_M` spacing, with the lever grid's kind of assumption: no
free pocket of the shape space narrower than the spacing (the body's points move by about
``l^2 / 2`` times a change of curvature, 0.04 mm for 0.05 1/m). A planner reaches about that by
melting a, bending the difference with a alone while b heats below its solidus, then melting b
and bending both together in Case 3 (melt + bend + solidify + bend + solidify, the sequential
plan, is some 30 s longer). Assumption A2: at every sample at which a segment is fully solid,
its coils and rods are at most ``T_hi``, the hottest any gets with the soft set-point held from
t = 0 plus :data:`COIL_CEILING_MARGIN_K` (:func:`coil_ceiling_c`; 66.6 + 1 C on the prototype);
the tests check it over random histories of the set-points.

**Motion part.** In the rigid mode the body twist ``(u0, v0, r0)`` satisfies
``|V(q, (0, 0)) [0, 0, u0, v0, r0]|_inf <= omega_max``, V depending on the shape only. The body
origin's speed ``|(u0, v0)|`` (the world velocity is ``R(phi) (u0, v0)``) is at most ``u_max(kappa)
= max_d max {d . (u0, v0)}`` over unit directions d: an LP per direction
(:func:`scipy.optimize.linprog`), on ``N_DIRECTIONS`` directions. The best grid direction is
within ``pi / N_DIRECTIONS`` of the fastest one, so the grid maximum divided by
``cos(pi / N_DIRECTIONS)`` over-estimates the speed: the bound stays valid. ``r_max(kappa)`` is
the LP ``max |r0|``. (:func:`rigid_twist_vertices` gives the exact maxima at the polytope's
vertices, a check.) Rigid driving at a fixed shape then takes
``T_rigid >= max((|dp| - tol_p) / u_max, (|dphi| - tol_phi) / r_max)``.

There is no useful speed limit over *all* shapes: the rigid wheel matrix loses rank where the
four wheels' rolling lines meet in one point (e.g. near kappa = (-58.8, -40.1) 1/m on the
prototype, a shape that curls the LUs into each other), and there a twist turns no wheel, so the
plant's ``pinv(V) omega`` makes arbitrarily fast body motion from bounded wheel speeds. So:

* Until a segment is first fully molten (not before ``melt_s``), the shape is the start shape,
  and the pose moves only by rigid driving at its limits. The speeds are evaluated at the start
  and at the target shape and the larger taken: that can only lower the bound, and keeps it the
  same whichever of two shapes within tolerance is called the start.
* A task with no segment to reshape either never melts a segment (``T >= T_rigid``) or melts one
  and must solidify it again (``T >= T_reshape = T_j(b = 0)``, ~184 s):
  ``T >= min(T_rigid, T_reshape)``.
* A task with a segment to reshape: ``T >= max(T_thermal, min(T_rigid, melt_s))``; the motion
  may overlap the heating, and ``T_thermal >= melt_s``, so in fact ``T >= T_thermal``.

Everything expensive (the thermal simulations, the lever grids, the LPs) is cached per robot
with :func:`functools.lru_cache`.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from twosr_mpc.config.params import CONTROL_PERIOD_S, Robot
from twosr_mpc.config.tasks import Task, wrap_angle
from twosr_mpc.errors import InputError
from twosr_mpc.model.case3 import case3_invariant
from twosr_mpc.model.collision import self_collision
from twosr_mpc.model.kinematics import LEVERS, check_model, get_kinematics
from twosr_mpc.model.modes import RIGID
from twosr_mpc.model.spiral import spiral_radius_m
from twosr_mpc.model.thermal import MELT_EPS, FibreThermal, time_until, transition_times
from twosr_mpc.model.thermal_nodes import NodalFibreThermal, nodal_transition_times
from twosr_mpc.model.wheels import wheel_functions

__all__ = [
    "N_DIRECTIONS",
    "LEVER_GRID_POINTS",
    "KAPPA_GRID_MARGIN",
    "THERMAL_SLACK_S",
    "ThermalLimits",
    "SegmentBound",
    "LowerBound",
    "thermal_limits",
    "reshape_time_lower_bound",
    "coil_ceiling_c",
    "remelt_time_lower_bound",
    "COIL_CEILING_MARGIN_K",
    "single_switch_time",
    "curvature_rate_limit",
    "bend_distance",
    "rigid_speed_limits",
    "rigid_twist_vertices",
    "task_time_lower_bound",
    "differential_time_lower_bound",
    "differential_step_count",
    "HYBRID_GRID_STEP_PER_M",
    "hybrid_window",
    "hybrid_order_free",
    "hybrid_orders",
]

#: Directions of the LP grid for the rigid body's speed (the maximum is inflated by
#: 1 / cos(pi / N_DIRECTIONS) = 1.0012).
N_DIRECTIONS = 64
#: Points per curvature axis of the grid on which the bend levers' minimum is taken.
LEVER_GRID_POINTS = 401
#: The curvature grids reach this factor times the limit 2 pi / l (RK4 stages may step past it).
KAPPA_GRID_MARGIN = 1.05
#: Subtracted from each thermal bound: the driver's current rise at the start (~0.03 s of full
#: power) and rounding of the crossing to the control step.
THERMAL_SLACK_S = 0.1
#: Largest spacing of the curvature grid on which a hybrid plan's window is checked for
#: self-collision (1/m; :func:`hybrid_order_free`).
HYBRID_GRID_STEP_PER_M = 0.05
#: Assumption A2's margin: at a solid sample no coil or rod is hotter than this above the hottest
#: either gets with the soft set-point held (K).
COIL_CEILING_MARGIN_K = 1.0

_SEGMENT_MODES = {0: ((1, 0), (1, 1)), 1: ((0, 1), (1, 1))}

#: The plant's segment models the bound is computed for (those of
#: :data:`twosr_mpc.plants.thermal.SEGMENT_MODELS`).
SEGMENT_MODELS = ("nodal", "lumped")
SegmentModel = FibreThermal | NodalFibreThermal


# --------------------------------------------------------------------------- thermal part


class _SingleSwitch:
    """The soft set-point from t = 0 (the fastest heating) and cuts to the rigid set-point.

    Segment 0 is simulated; the segments are identical and independent. Sample i is the state
    after i control steps (the plant's samples); a step that starts from a molten sample may bend.
    """

    def __init__(self, robot: Robot, dt_s: float, segments: str) -> None:
        th = robot.thermal
        self.dt = dt_s
        self._soft = np.full(2, th.soft_setpoint_c)
        self._rigid = np.full(2, th.rigid_setpoint_c)
        self._limit = int(math.ceil(20.0 * max(th.melt_time_s, th.solidify_time_s) / dt_s))
        self._sim = _segment_model(robot, segments)
        self._states = [self._sim.copy()]
        self._soft_prefix = [0]  # molten samples among 0 .. i-1
        self.max_current_a = th.max_current_a
        self.peak_current_a = 0.0
        while self._sim.stiffness[0] != "soft":
            if len(self._states) > self._limit:
                raise InputError("the thermal model never melts the segment with the soft "
                                 "set-point (the heater cannot reach the melting point)")
            self._extend()
        self.first_melt_index = len(self._states) - 1

    def _extend(self) -> None:
        molten = self._sim.stiffness[0] == "soft"
        self._sim.step(self._soft, self.dt)
        self.peak_current_a = max(self.peak_current_a, float(self._sim.heater_current_a[0]))
        self._states.append(self._sim.copy())
        self._soft_prefix.append(self._soft_prefix[-1] + int(molten))

    def state(self, k: int) -> SegmentModel:
        while len(self._states) <= k:
            self._extend()
        return self._states[k]

    def soft_before(self, k: int) -> int:
        self.state(k)
        return self._soft_prefix[k]

    def cut(self, k: int, full: bool) -> tuple[int, int | None]:
        """Rigid set-point from sample k: (molten samples from k on, first solid sample after).

        With ``full=False`` the simulation stops as soon as the molten samples after the cut are
        all counted (the segment left the molten state, or cools without having reached it); the
        second value is then ``None``.
        """
        sim = self.state(k).copy()
        before = self.soft_before(k)
        n_after, i = 0, k
        prev_c = float(sim.temperature_c[0])
        while i - k <= self._limit:
            state = sim.stiffness[0]
            if state == "soft":
                n_after += 1
            elif state == "rigid" and before + n_after > 0 and i > k:
                return n_after, i
            elif not full:
                if n_after > 0:
                    return n_after, None  # left the molten state while cooling
                now = float(sim.temperature_c[0])
                if i > k and now <= prev_c and before == 0:
                    return 0, None  # no longer warming, never molten: it will not melt now
                prev_c = now
            sim.step(self._rigid, self.dt)
            i += 1
        return n_after, None

    def molten_steps(self, k: int) -> int:
        return self.soft_before(k) + self.cut(k, full=False)[0]

    def fastest(self, n_required: int) -> tuple[int, int]:
        """(cut sample, completion sample) of the earliest single switch that gives at least
        ``n_required`` molten samples (>= 1)."""
        n_required = max(1, int(n_required))
        hi = self.first_melt_index + n_required  # heating alone gives n_required molten samples
        lo = -1  # cut before sample 0: nothing happens
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if self.molten_steps(mid) >= n_required:
                hi = mid
            else:
                lo = mid
        _, done = self.cut(hi, full=True)
        if done is None:
            raise InputError("the thermal model never solidifies the segment again")
        return hi, done


def _segment_model(robot: Robot, segments: str, initial_c: float | None = None) -> SegmentModel:
    """A fresh thermal model of the plant's segments (at the ambient, or all at ``initial_c``)."""
    if segments not in SEGMENT_MODELS:
        raise InputError(f"segments must be one of {', '.join(SEGMENT_MODELS)}, got {segments!r}")
    if segments == "nodal":
        return NodalFibreThermal(robot, initial_c=initial_c)
    return FibreThermal(robot, initial_c=initial_c)


@functools.lru_cache(maxsize=16)
def _single_switch(robot: Robot, segments: str = "nodal") -> _SingleSwitch:
    return _SingleSwitch(robot, CONTROL_PERIOD_S, segments)


@functools.lru_cache(maxsize=16)
def _solidify_steps(robot: Robot, dt_s: float, segments: str = "nodal") -> int:
    """Steps from the alloy just molten, coil and rod at the liquidus, no current, to solid."""
    th = robot.thermal
    if segments == "lumped":
        sim: SegmentModel = FibreThermal(robot, initial_melt=1.0 - MELT_EPS)  # at the liquidus
    else:  # every section at the liquidus (molten: its enthalpy is H_liq)
        sim = _segment_model(robot, segments, th.melting_point_c)
    rigid = np.full(2, th.rigid_setpoint_c)
    limit = int(math.ceil(20.0 * th.solidify_time_s / dt_s))
    took_s = time_until(sim, rigid, lambda s: s.stiffness[0] == "rigid", dt_s, limit * dt_s)
    if math.isinf(took_s):
        raise InputError("the thermal model never solidifies the segment again")
    return round(took_s / dt_s)


@dataclass(frozen=True)
class ThermalLimits:
    """The thermal figures of one segment, from the ambient, at the control step.

    Attributes
    ----------
    melt_s : float
        First sample at which the segment is fully molten, heating at the limit from t = 0: no
        history melts it sooner.
    solidify_s : float
        The least time from a molten sample to the first fully solid one: the alloy just molten,
        coil and rod at the liquidus, no current.
    solidify_after_first_melt_s : float
        For comparison: from the first molten sample of the fastest heating, with the rigid
        set-point from then on (the coil and rod are then ~2 K above the alloy).
    solidify_from_soft_setpoint_s : float
        For comparison: from a molten segment held at the soft set-point throughout
        (:func:`twosr_mpc.model.thermal.transition_times`).
    reshape_min_s : float
        ``T_j`` for a segment that melts at all (one molten step): what any reshaping costs.
    single_switch_min_s : float
        The time the single switch reaches for one molten step (achievable, not a bound).
    peak_current_a, max_current_a : float
        The largest heater current of the heating simulation, and the limit it must respect.
    dt_s : float
        The control step of the simulations.
    """

    melt_s: float
    solidify_s: float
    solidify_after_first_melt_s: float
    solidify_from_soft_setpoint_s: float
    reshape_min_s: float
    single_switch_min_s: float
    peak_current_a: float
    max_current_a: float
    dt_s: float


@functools.lru_cache(maxsize=16)
def thermal_limits(robot: Robot, segments: str = "nodal") -> ThermalLimits:
    """Melt and solidify figures the thermal bound is built from (module docstring), for the
    plant's segment model ``segments`` (``"nodal"`` or ``"lumped"``)."""
    sw = _single_switch(robot, segments)
    dt = sw.dt
    k = sw.first_melt_index
    _, done = sw.cut(k, full=True)
    if done is None:
        raise InputError("the thermal model never solidifies the segment again")
    times = nodal_transition_times if segments == "nodal" else transition_times
    nominal = times(robot, robot.thermal.ambient_c)["solidify_s"]
    return ThermalLimits(
        melt_s=k * dt,
        solidify_s=_solidify_steps(robot, dt, segments) * dt,
        solidify_after_first_melt_s=(done - k) * dt,
        solidify_from_soft_setpoint_s=float(nominal),
        reshape_min_s=reshape_time_lower_bound(robot, 0.0, segments),
        single_switch_min_s=single_switch_time(robot, 0.0, segments),
        peak_current_a=sw.peak_current_a,
        max_current_a=sw.max_current_a,
        dt_s=dt,
    )


def _molten_steps(soft_s: float, dt_s: float) -> int:
    if not (math.isfinite(soft_s) and soft_s >= 0.0):
        raise InputError(f"soft_s must be a finite number >= 0, got {soft_s!r}")
    return max(1, math.ceil(soft_s / dt_s - 1e-9))


def reshape_time_lower_bound(robot: Robot, soft_s: float, segments: str = "nodal") -> float:
    """Least time (s) for a segment to melt, be molten for ``soft_s`` and be solid again.

    ``melt_s + (n - 1) dt + solidify_s - THERMAL_SLACK_S`` with ``n = ceil(soft_s / dt)`` molten
    steps, at least one (``soft_s = 0``: a segment that melts at all). Module docstring, item (3).
    """
    dt = CONTROL_PERIOD_S
    n = _molten_steps(soft_s, dt)
    first = _single_switch(robot, segments).first_melt_index
    return max(0.0, (first + n - 1 + _solidify_steps(robot, dt, segments)) * dt
               - THERMAL_SLACK_S)


def _hottest_coil_c(sim: SegmentModel) -> float:
    if isinstance(sim, NodalFibreThermal):
        return float(max(np.max(sim.section_coil_temperature_c[0]),
                         np.max(sim.section_rod_temperature_c[0])))
    return float(max(sim.coil_temperature_c[0], sim.rod_temperature_c[0]))


@functools.lru_cache(maxsize=16)
def coil_ceiling_c(robot: Robot, segments: str = "nodal") -> float:
    """``T_hi`` of assumption A2 (C): the hottest any coil or rod gets with the soft set-point
    held from t = 0 (for 20 times the paper's melting time, at the control step), plus
    :data:`COIL_CEILING_MARGIN_K`."""
    th = robot.thermal
    sim = _segment_model(robot, segments)
    soft = np.full(2, th.soft_setpoint_c)
    hottest = th.ambient_c
    for _ in range(int(math.ceil(20.0 * th.melt_time_s / CONTROL_PERIOD_S))):
        sim.step(soft, CONTROL_PERIOD_S)
        hottest = max(hottest, _hottest_coil_c(sim))
    return hottest + COIL_CEILING_MARGIN_K


@functools.lru_cache(maxsize=16)
def remelt_time_lower_bound(robot: Robot, segments: str = "nodal") -> float:
    """``R`` (s): the least time from a sample at which a segment is fully solid to one at which
    it is fully molten, whatever the history (module docstring, two segments): the envelope that
    starts with the alloy at the solidus and every coil and rod at ``T_hi``
    (:func:`coil_ceiling_c`) and heats at the current limit throughout, at the control step."""
    th = robot.thermal
    t_hi = coil_ceiling_c(robot, segments)
    sim: SegmentModel
    if segments == "nodal":
        sim = NodalFibreThermal.from_state(robot, th.solidus_c, t_hi, t_hi)
    else:
        sim = FibreThermal.from_state(robot, 0.0, t_hi, t_hi, th.solidus_c)
    # the outer loop saturates at the current limit for any reading below its set-point
    flat_out = np.full(2, th.thermistor_max_c)
    limit = 20.0 * th.melt_time_s
    took = time_until(sim, flat_out, lambda s: s.stiffness[0] == "soft", CONTROL_PERIOD_S, limit)
    if math.isinf(took):
        raise InputError("the heater cannot melt the segment again")
    return took


@functools.lru_cache(maxsize=512)
def _single_switch_steps(robot: Robot, n_required: int,
                         segments: str = "nodal") -> tuple[int, int]:
    return _single_switch(robot, segments).fastest(n_required)


def single_switch_time(robot: Robot, soft_s: float, segments: str = "nodal") -> float:
    """The completion time (s) of the single switch that leaves the segment molten for
    ``soft_s``: soft set-point from t = 0, rigid from the earliest step that suffices.

    A time a planner can reach thermally (not a bound): the thermal optimum lies between
    :func:`reshape_time_lower_bound` and this.
    """
    _, done = _single_switch_steps(robot, _molten_steps(soft_s, CONTROL_PERIOD_S), segments)
    return done * CONTROL_PERIOD_S


# --------------------------------------------------------------------------- curvature rates


def _kappa_axis(robot: Robot, n: int) -> np.ndarray:
    kmax = robot.geometry.kappa_max_per_m * KAPPA_GRID_MARGIN
    return np.linspace(-kmax, kmax, n)


@functools.lru_cache(maxsize=16)
def _min_abs_levers(robot: Robot) -> tuple[float, ...]:
    """Lower bounds of |lever| (m^2) of each entry of :data:`LEVERS` over both curvatures."""
    lev = get_kinematics(robot, "exact").levers
    assert lev is not None
    n = LEVER_GRID_POINTS
    ks = _kappa_axis(robot, n)
    k1, k2 = np.meshgrid(ks, ks, indexing="ij")
    qs = np.zeros((5, n * n))
    qs[3], qs[4] = k1.ravel(), k2.ravel()
    vals = np.asarray(lev.map(n * n)(qs)).reshape(len(LEVERS), n, n)
    out = []
    for grid in np.abs(vals):
        step = max(float(np.max(np.abs(np.diff(grid, axis=0)))),
                   float(np.max(np.abs(np.diff(grid, axis=1)))))
        out.append(float(np.min(grid)) - step)
    return tuple(out)


def curvature_rate_limit(robot: Robot, segment: int, model: str = "exact") -> float:
    """Largest |d kappa_j / dt| (1/(m s)) the plant can give segment ``segment`` (0 or 1).

    The maximum over the soft modes that bend it of the sum of both LU inputs' rates, each LU at
    ``rho_w omega_max`` (module docstring, item (2)).
    """
    if segment not in (0, 1):
        raise InputError(f"segment must be 0 or 1, got {segment!r}")
    speed = robot.geometry.wheel_radius_m * robot.motors.max_wheel_speed_rad_s
    if check_model(model) == "exact":
        thr = robot.kinematics.singular_lever_m2
        mins = _min_abs_levers(robot)
        best = 0.0
        for mode in _SEGMENT_MODES[segment]:
            rate = sum(1.0 / max(mins[i], thr) for i, (m, _c) in enumerate(LEVERS) if m == mode)
            best = max(best, rate)
        return speed * best
    sp, g = robot.spiral, robot.geometry
    alpha = g.kappa_max_per_m * KAPPA_GRID_MARGIN * g.segment_length_m  # unsmoothed |kappa l|

    def k_rate(k: int) -> float:  # K_k at the largest curvature (it grows with |kappa|)
        rho = spiral_radius_m(alpha, k + 1, robot)
        return sp.m[k] / (g.segment_length_m * rho)

    return speed * max(k_rate(0) + k_rate(1), 2.0 * k_rate(2))


def bend_distance(kappa_start: float, kappa_target: float, robot: Robot,
                  tolerance: float) -> float:
    """The least curvature travel (1/m) that brings a segment within ``tolerance`` of the target.

    From a start beyond ``pi / l`` the travel may begin at ``sign(kappa) pi / l`` instead (an
    earlier plant clipped such a curvature there at once in Case 3; the plant now keeps it, so
    this only makes the bound looser).
    """
    direct = abs(kappa_target - kappa_start)
    lim = robot.geometry.kappa_max_both_per_m
    if abs(kappa_start) > lim:
        direct = min(direct, abs(kappa_target - math.copysign(lim, kappa_start)))
    return max(0.0, direct - tolerance)


# --------------------------------------------------------------------------- body speeds


def _rigid_matrix(robot: Robot, kappa1: float, kappa2: float) -> np.ndarray:
    q = np.array([0.0, 0.0, 0.0, kappa1, kappa2])
    return np.asarray(wheel_functions(robot)(q, np.array(RIGID, dtype=float)))[:, 2:5]


@functools.lru_cache(maxsize=256)
def rigid_speed_limits(kappa1: float, kappa2: float, robot: Robot,
                       n_directions: int = N_DIRECTIONS) -> tuple[float, float]:
    """Upper bounds on the rigid body's origin speed (m/s) and yaw rate (rad/s) at a shape.

    LPs over the body twists ``(u0, v0, r0)`` with ``|V (0, 0, u0, v0, r0)|_inf <= omega_max``:
    ``max d . (u0, v0)`` for ``n_directions`` unit directions d (by the symmetry of the set only
    half of them are solved), the largest divided by ``cos(pi / n_directions)``, and
    ``max r0``. ``inf`` where V has lost rank (the LP is unbounded).
    """
    if not (isinstance(n_directions, int) and n_directions >= 4):
        raise InputError(f"n_directions must be an integer >= 4, got {n_directions!r}")
    vmat = _rigid_matrix(robot, float(kappa1), float(kappa2))
    w = robot.motors.max_wheel_speed_rad_s
    a_ub = np.vstack([vmat, -vmat])
    b_ub = np.full(8, w)
    free = [(None, None)] * 3

    def support(c: np.ndarray) -> float:
        res = linprog(-c, A_ub=a_ub, b_ub=b_ub, bounds=free, method="highs")
        if res.status == 3:  # unbounded: V has lost rank at this shape
            return math.inf
        if res.status != 0 or not np.isfinite(res.fun):
            raise InputError(f"rigid-speed LP failed at kappa = ({kappa1}, {kappa2}): "
                             f"{res.message}")
        return -float(res.fun)

    n_half = (n_directions + 1) // 2  # h(d) = h(-d): the set of twists is symmetric
    thetas = 2.0 * math.pi * np.arange(n_half) / n_directions
    speed = max(support(np.array([math.cos(t), math.sin(t), 0.0])) for t in thetas)
    yaw = support(np.array([0.0, 0.0, 1.0]))
    return speed / math.cos(math.pi / n_directions), yaw


def rigid_twist_vertices(vmat: np.ndarray, omega_max: float) -> np.ndarray:
    """The vertices (k, 3) of ``{t : |vmat t|_inf <= omega_max}`` for a 4 x 3 ``vmat`` of rank 3.

    Every vertex makes three of the eight constraints active; the convex functions speed and
    |yaw rate| take their maximum over the polytope at one of them (an exact check of
    :func:`rigid_speed_limits`).
    """
    vmat = np.asarray(vmat, dtype=float)
    out = []
    for rows in itertools.combinations(range(vmat.shape[0]), 3):
        sub = vmat[list(rows)]
        if abs(np.linalg.det(sub)) < 1e-12 * max(1.0, float(np.max(np.abs(sub)))) ** 3:
            continue
        for signs in itertools.product((-1.0, 1.0), repeat=3):
            t = np.linalg.solve(sub, omega_max * np.asarray(signs))
            if np.max(np.abs(vmat @ t)) <= omega_max * (1.0 + 1e-9):
                out.append(t)
    return np.asarray(out).reshape(-1, 3)


def _motion_time(dp: float, dphi: float, speed: float, yaw: float) -> float:
    """Least time to move dp (m) and turn dphi (rad) at these limits (0 for an infinite one)."""
    return max(dp / speed if dp > 0 else 0.0, dphi / yaw if dphi > 0 else 0.0)


# --------------------------------------------------------------------------- the bound


@dataclass(frozen=True)
class SegmentBound:
    """The thermal bound of one segment.

    Attributes
    ----------
    segment : int
        0 (VSS1) or 1 (VSS2).
    needs_reshape : bool
        Its curvature must change by more than the tolerance.
    curvature_change_per_m : float
        ``|kappa_target - kappa_start|``.
    bend_distance_per_m : float
        The least curvature travel while molten (:func:`bend_distance`).
    max_curvature_rate_per_m_s : float
        :func:`curvature_rate_limit`.
    melt_s, bend_s, solidify_s : float
        The earliest full melt, the least time molten (whole steps), and the rest up to
        ``total_s`` (the cooling from the last molten step, less the slack); zeros when no
        reshape is needed.
    total_s : float
        ``T_j``, 0 when no reshape is needed.
    single_switch_s : float
        What the single switch reaches (:func:`single_switch_time`; not a bound), 0 when no
        reshape is needed.
    """

    segment: int
    needs_reshape: bool
    curvature_change_per_m: float
    bend_distance_per_m: float
    max_curvature_rate_per_m_s: float
    melt_s: float
    bend_s: float
    solidify_s: float
    total_s: float
    single_switch_s: float


@dataclass(frozen=True)
class LowerBound:
    """A lower bound on a task's time through the thermal plant (module docstring).

    Attributes
    ----------
    total_s : float
        The bound.
    thermal_s : float
        ``max_j T_j`` over the segments to reshape (0 when none).
    motion_s : float
        The motion bound of the case that applies: ``min(T_rigid, melt_s)`` for a task with a
        segment to reshape (the start shape holds until a segment first melts), ``T_rigid``
        otherwise.
    segments : tuple of SegmentBound
    differential_s : float
        ``T_differential`` when both curvatures must change and by amounts that differ by more
        than twice the tolerance (exact model), else 0.
    rigid_motion_s : float
        ``T_rigid``: rigid driving at the start shape's speed limits.
    reshape_any_s : float
        ``T_reshape``: what melting any segment costs at least.
    binding : str
        What sets the bound: ``"thermal"``, ``"motion"`` or ``"none"`` (zero).
    model : str
    explanation : str
    """

    total_s: float
    thermal_s: float
    motion_s: float
    segments: tuple[SegmentBound, SegmentBound]
    differential_s: float
    rigid_motion_s: float
    reshape_any_s: float
    binding: str
    model: str
    explanation: str


def task_time_lower_bound(task: Task, robot: Robot, model: str = "exact",
                          segments: str = "nodal") -> LowerBound:
    """A task time that no planner running through the thermal plant can beat.

    Parameters
    ----------
    task : Task
    robot : Robot
        The plant's robot (the true one).
    model : {"exact", "paper"}
        The kinematic model the plant moves the robot with.
    segments : {"nodal", "lumped"}
        The plant's segment model.

    Returns
    -------
    LowerBound
    """
    check_model(model)
    tol = task.tol(robot)
    s, t = task.start_q, task.target_q
    dt = CONTROL_PERIOD_S
    th = thermal_limits(robot, segments)
    segs = []
    for j in (0, 1):
        change = abs(t[3 + j] - s[3 + j])
        rate = curvature_rate_limit(robot, j, model)
        need = change > tol.curvature_per_m
        dist = bend_distance(s[3 + j], t[3 + j], robot, tol.curvature_per_m) if need else 0.0
        if need:
            bend = dist / rate
            total = reshape_time_lower_bound(robot, bend, segments)
            melt = th.melt_s
            soft_s = max(1, math.ceil(bend / dt - 1e-9)) * dt
            segs.append(SegmentBound(j, True, change, dist, rate, melt, soft_s,
                                     max(0.0, total - melt - soft_s), total,
                                     single_switch_time(robot, bend, segments)))
        else:
            segs.append(SegmentBound(j, False, change, 0.0, rate, 0.0, 0.0, 0.0, 0.0, 0.0))
    dp = max(0.0, math.hypot(t[0] - s[0], t[1] - s[1]) - tol.position_m)
    dphi = max(0.0, abs(float(wrap_angle(t[2] - s[2]))) - tol.orientation_rad)
    u_s, r_s = rigid_speed_limits(float(s[3]), float(s[4]), robot)
    u_t, r_t = rigid_speed_limits(float(t[3]), float(t[4]), robot)
    rigid = _motion_time(dp, dphi, max(u_s, u_t), max(r_s, r_t))
    thermal = max(sg.total_s for sg in segs)
    differential = differential_time_lower_bound(task, robot, model, segments)
    reshape_any = th.reshape_min_s
    names = ("VSS1", "VSS2")
    limits = (f"rigid at the start shape (<= {max(u_s, u_t) * 1e3:.1f} mm/s, "
              f"<= {max(r_s, r_t):.3f} rad/s) >= {rigid:.3f} s")
    if any(sg.needs_reshape for sg in segs):
        motion = min(rigid, th.melt_s)
        total = max(thermal, differential, motion)
        binding = "thermal" if max(thermal, differential) >= motion else "motion"
        parts = [f"{names[sg.segment]} must change kappa by {sg.curvature_change_per_m:.3g} 1/m "
                 f"(> {tol.curvature_per_m:g}): molten by {sg.melt_s:.2f} s, molten for >= "
                 f"{sg.bend_s:.2f} s (<= {sg.max_curvature_rate_per_m_s:.1f} 1/(m s)), solid "
                 f"again by {sg.total_s:.2f} s" for sg in segs if sg.needs_reshape]
        if differential > 0.0:
            if hybrid_orders(task, robot, model):
                parts.append(f"kappa1 - kappa2 must change: one segment bends alone, the other "
                             f"then melts (>= {remelt_time_lower_bound(robot, segments):.2f} s)"
                             f" or the first solidifies between: >= {differential:.2f} s")
            else:
                parts.append(f"kappa1 - kappa2 must change, and neither segment can bend it "
                             f"alone without curling the body into itself: one segment "
                             f"solidifies between: >= {differential:.2f} s")
        text = "; ".join(parts) + f"; motion: {limits}; bound = {total:.2f} s ({binding})"
    else:
        motion = rigid
        total = min(rigid, reshape_any)
        binding = "none" if total <= 0.0 else "motion" if rigid <= reshape_any else "thermal"
        text = (f"no segment to reshape: {limits}; melting any costs >= {reshape_any:.2f} s; "
                f"bound = {total:.3f} s")
    return LowerBound(total, thermal, motion, (segs[0], segs[1]), differential, rigid,
                      reshape_any, binding, model, text)


def differential_step_count(task: Task, robot: Robot, model: str = "exact") -> int | None:
    """``n_D`` (module docstring, two segments): the least number of steps with one segment
    molten and the other fully solid that the model needs to change what a Case-3 bend keeps,
    ``phi(kappa1) - phi(kappa2)`` (``kappa1 - kappa2`` in the exact model), as the task asks;
    ``None`` when the task does not change both curvatures, or changes that difference by no
    more than twice the curvature tolerance."""
    tol = task.tol(robot).curvature_per_m
    s, t = task.start_q, task.target_q
    if not all(abs(t[3 + j] - s[3 + j]) > tol for j in (0, 1)):
        return None
    phi = case3_invariant(robot, check_model(model)).phi
    gap = abs((phi(t[3]) - phi(t[4])) - (phi(s[3]) - phi(s[4]))) - 2.0 * tol
    if gap <= 0.0:
        return None
    rate = max(curvature_rate_limit(robot, j, model) for j in (0, 1))
    return max(1, math.ceil(gap / (rate * CONTROL_PERIOD_S) - 1e-9))


def hybrid_window(task: Task, robot: Robot, first: int,
                  model: str = "exact") -> tuple[float, float]:
    """The curvatures segment ``first`` may have when the last single step of a task ends
    (module docstring, two segments), the other segment at its start curvature: those with
    ``|D - D_target| <= 2 tol_kappa``, ``D = phi(kappa1) - phi(kappa2)``.

    Parameters
    ----------
    task : Task
    robot : Robot
    first : {0, 1}
        The segment that bends alone (``a``).
    model : {"exact", "paper"}

    Returns
    -------
    tuple of float
        The window's ends (1/m), the lower first.
    """
    if first not in (0, 1):
        raise InputError(f"first must be segment 0 or 1, not {first!r}")
    inv = case3_invariant(robot, check_model(model))
    tol = task.tol(robot).curvature_per_m
    s, t = task.start_q, task.target_q
    d_target = float(inv.phi(t[3]) - inv.phi(t[4]))
    other = float(inv.phi(s[4 - first]))
    centre = other + d_target if first == 0 else other - d_target
    ends = sorted(float(inv.inverse(centre + k * 2.0 * tol)) for k in (-1.0, 1.0))
    return ends[0], ends[1]


def hybrid_order_free(task: Task, robot: Robot, first: int, model: str = "exact") -> bool:
    """Whether some shape of :func:`hybrid_window` (segment ``first`` in the window, the other
    at its start curvature) is free of self-collision, on a grid no coarser than
    :data:`HYBRID_GRID_STEP_PER_M`: ``False`` means that ``first`` cannot be the segment that
    is molten at the last single step of any run that reaches the task (module docstring)."""
    lo, hi = hybrid_window(task, robot, first, model)
    return _window_free(robot, first, tuple(float(v) for v in task.start_q), lo, hi)


def hybrid_orders(task: Task, robot: Robot, model: str = "exact") -> tuple[int, ...]:
    """The segments that may bend the difference alone, the last single step's window free
    (:func:`hybrid_order_free`); empty when no hybrid plan can reach the task."""
    return tuple(first for first in (0, 1) if hybrid_order_free(task, robot, first, model))


@functools.lru_cache(maxsize=1024)
def _window_free(robot: Robot, first: int, start: tuple[float, ...], lo: float,
                 hi: float) -> bool:
    n = max(2, math.ceil((hi - lo) / HYBRID_GRID_STEP_PER_M) + 1)
    q = np.array(start)
    for kappa in np.linspace(lo, hi, n):
        q[3 + first] = kappa
        if self_collision(q, robot) is None:
            return True
    return False


def differential_time_lower_bound(task: Task, robot: Robot, model: str = "exact",
                                  segments: str = "nodal") -> float:
    """``T_differential`` (s): the bound of a task whose two curvatures must both change, by
    amounts whose difference (in what a Case-3 bend keeps) changes by more than twice the
    curvature tolerance (module docstring); 0 for any other task. Where neither segment's
    window is free of self-collision (:func:`hybrid_order_free`), the bound of one segment
    solidifying between the bends.

    Parameters
    ----------
    task : Task
    robot : Robot
    model : {"exact", "paper"}
    segments : {"nodal", "lumped"}
    """
    n_d = differential_step_count(task, robot, model)
    if n_d is None:
        return 0.0
    dt = CONTROL_PERIOD_S
    th = thermal_limits(robot, segments)
    sequential = th.solidify_s + dt
    if hybrid_orders(task, robot, model):
        middle = min((n_d - 1) * dt + remelt_time_lower_bound(robot, segments), sequential)
    else:
        middle = sequential
    return max(0.0, th.melt_s + middle + th.solidify_s - THERMAL_SLACK_S)
