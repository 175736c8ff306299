"""The fastest a hybrid plan can be with the robot's heater set-points: a measured ceiling.

The lower bound of :mod:`twosr_mpc.analysis.bounds` holds for any heater history. A planner that
keeps to the heater switch bound (each heater's request changes at most twice per intended
transition: on, then off) and uses the robot file's set-points (rigid, warm, soft) cannot reach
it on a task whose curvatures change by amounts that differ by more than twice the tolerance:
the anchor of the first bend waits below its solidus before it melts, and the segment that bent
first waits molten at the soft set-point while the anchor melts, then cools from there.
:func:`hybrid_schedule_ceiling` measures how close such a planner can come, with the plant's own
segment model (:class:`~twosr_mpc.model.thermal_nodes.NodalFibreThermal`) and the motion at the
bound's limits, for the *hybrid* plan, the fastest kind of plan for such a task by the bound's
derivation (melt + bend + remelt + bend + solidify):

* segment ``a`` at the soft set-point from t = 0. It bends the difference of the curvatures
  alone for ``n_D`` steps (the bound's count, both units' rates added) from its first molten
  sample. Its request goes to rigid at a sample ``c_a``.
* segment ``b`` at the warm set-point from t = 0, at the soft one from a sample ``t_b``, at
  rigid from a sample ``c_b``. ``t_b`` may come before the single bend ends, but ``b`` must be
  fully solid at every sample from which a step of the single bend starts.
* both bend together in Case 3 from the first sample after the single bend at which ``b`` is
  molten, for as many steps as ``b``'s own travel needs at the bound's rate. Both must be molten
  at every sample from which a step of it starts.
* the plan is done at the first sample at which both are solid again.

``t_b``, ``c_a`` and ``c_b`` are each the earliest that meets its constraint, found by bisection.
Each constraint is monotone in its time: a segment heated earlier is hotter at every later
time, and one whose heater is cut earlier is colder (the comparison principle of the thermal
network, as in the bound's derivation). An earlier ``t_b`` starts the joint bend no later, and
an earlier cut solidifies the segment no later. Both assignments of ``a`` and ``b`` are tried.

The result is the least done time of this family, with no margin anywhere: ``b`` reaches its
solidus just after the single bend's last step, and each heater is cut as late as keeps its
segment molten through the joint bend's last step. No planner that keeps the switch bound and
these set-points does better with a hybrid plan. The other plans are slower: the joint plan
cannot change the difference, and the sequential one needs two whole cycles of one segment.
It is a ceiling measured over the schedule's three times, not a proof for every controller: a
controller free to choose other set-points, or to switch more often, could come closer to the
bound.

A hybrid plan needs the shape at the end of its single bend (segment ``a`` in the bound's
window, :func:`~twosr_mpc.analysis.bounds.hybrid_window`, ``b`` at its start curvature) free of
self-collision; where it is not, for both choices of ``a``
(:func:`~twosr_mpc.analysis.bounds.hybrid_order_free`), no hybrid plan reaches the task and
:func:`sequential_ceiling` measures the next kind, one segment's whole cycle after the other's:

* segment ``a`` at the soft set-point from t = 0, bending its own change alone from its first
  molten sample, its request to rigid at the earliest sample that keeps it molten through
  the bend;
* segment ``b`` at the warm set-point, at the soft one from the latest sample ``t_b`` at which
  it is still molten by ``a``'s first solid sample after the cut (no later: the bend would
  wait; no earlier: it would wait molten, hotter, and cool longer). ``b`` must be solid through
  ``a``'s bend. It bends its own change from ``max(its melt, a solid)``, and its request goes
  to rigid as early as keeps it molten through that bend;
* done at ``b``'s first solid sample after its cut (``a`` is solid from before ``b``'s bend).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

from twosr_mpc.analysis.bounds import (
    THERMAL_SLACK_S,
    bend_distance,
    curvature_rate_limit,
    differential_step_count,
    hybrid_orders,
    task_time_lower_bound,
)
from twosr_mpc.config.params import CONTROL_PERIOD_S, Robot
from twosr_mpc.config.tasks import Task
from twosr_mpc.errors import InputError
from twosr_mpc.model.thermal_nodes import NodalFibreThermal

__all__ = ["HORIZON_S", "HybridSchedule", "CycleSchedule", "SequentialSchedule",
           "differential_steps", "hybrid_schedule_ceiling", "cycle_ceiling",
           "sequential_ceiling", "setpoint_ceiling_s", "replay", "replay_sequential"]

#: How long any one segment is simulated at most (s): far beyond a heating cycle.
HORIZON_S = 600.0

_Until = Callable[[int, NodalFibreThermal], bool]


@dataclass(frozen=True)
class HybridSchedule:
    """The hybrid plan of :func:`hybrid_schedule_ceiling`. Times in seconds from the start,
    sample times (multiples of the control period) unless said otherwise.

    Attributes
    ----------
    done_s : float
        The first sample at which both segments are solid again, less the bound's
        :data:`~twosr_mpc.analysis.bounds.THERMAL_SLACK_S`: the ceiling.
    first : int
        Segment ``a``, which bends the difference alone (0 or 1).
    single_steps, joint_steps : int
        Steps of the single bend (``a`` alone) and of the joint (Case 3) bend.
    melt_a_s : float
        ``a``'s first molten sample, where the single bend starts.
    b_soft_s : float
        ``t_b``: ``b``'s soft request.
    joint_s : float
        The joint bend's first sample (``b``'s first molten sample, or the single bend's end).
    cut_a_s, cut_b_s : float
        ``c_a``, ``c_b``: each request back to rigid.
    a_solid_s, b_solid_s : float
        Each segment's first solid sample after its cut.
    """

    done_s: float
    first: int
    single_steps: int
    joint_steps: int
    melt_a_s: float
    b_soft_s: float
    joint_s: float
    cut_a_s: float
    cut_b_s: float
    a_solid_s: float
    b_solid_s: float


def differential_steps(task: Task, robot: Robot) -> int:
    """``n_D``: the bound's least count of steps with one segment molten and the other solid
    (:func:`~twosr_mpc.analysis.bounds.differential_step_count`).

    Raises
    ------
    InputError
        When the task does not change both curvatures, by amounts that differ by more than
        twice the curvature tolerance (its bound has no differential part).
    """
    n = differential_step_count(task, robot)
    if n is None:
        raise InputError(f"task {task.name!r} does not change its two curvatures by amounts "
                         f"that differ by more than twice the tolerance: no hybrid plan")
    return n


class _Segment:
    """One segment's trajectories (column 0 of the nodal model) under set-point schedules."""

    def __init__(self, robot: Robot) -> None:
        th = robot.thermal
        self.dt = CONTROL_PERIOD_S
        self.limit = int(HORIZON_S / self.dt)
        self.setpoints = {"rigid": th.rigid_setpoint_c, "warm": th.warm_setpoint_c,
                          "soft": th.soft_setpoint_c}

    def run(self, start: NodalFibreThermal, setpoint: str, until: _Until,
            keep: bool = False) -> tuple[int, NodalFibreThermal, list[NodalFibreThermal]]:
        """Step a copy of ``start`` at ``setpoint`` until ``until(samples, model)``: the samples
        taken, the model then, and (with ``keep``) the state at every sample on the way."""
        sim = start.copy()
        sp = [self.setpoints[setpoint], self.setpoints["rigid"]]
        states = [sim.copy()] if keep else []
        for k in range(self.limit):
            if until(k, sim):
                return k, sim, states
            sim.step(sp, self.dt)
            if keep:
                states.append(sim.copy())
        raise InputError(f"the segment model reaches no end within {HORIZON_S:g} s at the "
                         f"{setpoint} set-point")

    def solid_after_cut(self, state: NodalFibreThermal) -> int:
        """Samples from a cut (rigid set-point from ``state`` on) to the first solid one."""
        return self.run(state, "rigid", lambda k, s: k > 0 and s.stiffness[0] == "rigid")[0]

    def molten_between(self, state: NodalFibreThermal, start: int, end: int) -> bool:
        """Whether the segment, cut at ``state``, is molten at every sample from ``start`` to
        ``end`` after the cut (``start`` may be negative: the samples before the cut are the
        caller's)."""
        first = max(start, 0)
        k, _, _ = self.run(state, "rigid",
                           lambda k, s: k > end or (k >= first and s.stiffness[0] != "soft"))
        return k > end


def _earliest(lo: int, hi: int, ok: Callable[[int], bool]) -> int:
    """The least integer in ``(lo, hi]`` at which ``ok`` holds, for ``ok`` monotone (false
    then true) and true at ``hi``."""
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return hi


@functools.lru_cache(maxsize=256)
def _schedule(robot: Robot, first: int, n_single: int, n_joint: int) -> HybridSchedule:
    seg = _Segment(robot)
    dt = seg.dt
    fresh = NodalFibreThermal(robot)
    melt_a = seg.run(fresh, "soft", lambda k, s: s.stiffness[0] == "soft")[0]
    single_end = melt_a + n_single  # the first sample after the single bend's last start
    warm = seg.run(fresh, "warm", lambda k, s: k >= single_end, keep=True)[2]

    def solid_through_single(t_b: int) -> bool:
        # b rigid at every sample from t_b to the single bend's last start, soft from t_b
        k, _, _ = seg.run(warm[t_b], "soft", lambda k, s: (
            t_b + k >= single_end or s.stiffness[0] != "rigid"))
        return t_b + k >= single_end

    t_b = 0 if solid_through_single(0) else _earliest(0, single_end, solid_through_single)
    melt_b = t_b + seg.run(warm[t_b], "soft", lambda k, s: (
        t_b + k >= single_end and s.stiffness[0] == "soft"))[0]
    joint = melt_b  # no earlier than single_end, by the stopping rule above
    last = joint + n_joint - 1  # the joint bend's last step starts here
    a_states = seg.run(fresh, "soft", lambda k, s: k >= last, keep=True)[2]
    b_states = seg.run(warm[t_b], "soft", lambda k, s: t_b + k >= last, keep=True)[2]

    # each cut as early as keeps its segment molten from the joint bend's first start to its
    # last (a is molten from melt_a on while heated; no cut before single_end can qualify)
    c_a = _earliest(single_end - 1, last,
                    lambda c: seg.molten_between(a_states[c], joint - c, last - c))
    c_b = _earliest(max(t_b, single_end) - 1, last,
                    lambda c: seg.molten_between(b_states[c - t_b], joint - c, last - c))
    a_solid = c_a + seg.solid_after_cut(a_states[c_a])
    b_solid = c_b + seg.solid_after_cut(b_states[c_b - t_b])
    done = max(a_solid, b_solid)
    return HybridSchedule(
        done_s=done * dt - THERMAL_SLACK_S, first=first, single_steps=n_single,
        joint_steps=n_joint, melt_a_s=melt_a * dt, b_soft_s=t_b * dt, joint_s=joint * dt,
        cut_a_s=c_a * dt, cut_b_s=c_b * dt, a_solid_s=a_solid * dt, b_solid_s=b_solid * dt)


def hybrid_schedule_ceiling(task: Task, robot: Robot) -> HybridSchedule:
    """The least done time of a hybrid plan for ``task`` on ``robot`` that keeps the heater
    switch bound and the robot file's set-points (module docstring), over both choices of the
    segment that bends first.

    Parameters
    ----------
    task : Task
        A task whose curvatures change by amounts that differ by more than twice the
        tolerance.
    robot : Robot
        The plant's robot.

    Returns
    -------
    HybridSchedule

    Raises
    ------
    InputError
        For a task without a differential part (:func:`differential_steps`), or one whose
        single bend would end in self-collision both ways (module docstring).
    """
    n_single = differential_steps(task, robot)
    tol = task.tol(robot).curvature_per_m
    best = None
    orders = hybrid_orders(task, robot)
    if not orders:
        raise InputError(f"task {task.name!r}: either segment's single bend would end in a "
                         f"shape that curls the body into itself: no hybrid plan")
    for first in orders:
        b = 1 - first
        travel = bend_distance(task.start_q[3 + b], task.target_q[3 + b], robot, tol)
        rate = curvature_rate_limit(robot, b)
        n_joint = max(1, math.ceil(travel / (rate * CONTROL_PERIOD_S) - 1e-9))
        plan = _schedule(robot, first, n_single, n_joint)
        if best is None or plan.done_s < best.done_s:
            best = plan
    assert best is not None
    return best



@dataclass(frozen=True)
class CycleSchedule:
    """The one-cycle plan of :func:`cycle_ceiling`. Times in seconds from the start, sample
    times.

    Attributes
    ----------
    done_s : float
        The first sample at which the bent segments are solid again, less the bound's
        :data:`~twosr_mpc.analysis.bounds.THERMAL_SLACK_S`: the ceiling.
    bend_steps : int
        Steps of the bend (the largest of the reshaped segments' counts at the bound's rates).
    melt_s, cut_s, solid_s : float
        The first molten sample (the bend starts), the request back to rigid, the first solid
        sample after it.
    """

    done_s: float
    bend_steps: int
    melt_s: float
    cut_s: float
    solid_s: float


def cycle_ceiling(task: Task, robot: Robot) -> CycleSchedule:
    """The least done time of a plan that reshapes ``task``'s segments in one heating cycle
    each and one bend (one segment alone, or both together in Case 3), keeping the heater
    switch bound and the robot file's set-points, with no margin anywhere.

    The segments reshaped are heated at the soft set-point from t = 0 (the two segments are
    one model, so both are molten at the same sample); the bend starts at the first molten
    sample and takes as many steps as the bound's count for the segment that needs most
    (its travel at :func:`~twosr_mpc.analysis.bounds.curvature_rate_limit`); the request goes
    back to rigid at the earliest sample that keeps the segment molten at every start of a
    bend step (found by bisection, the constraint monotone as in :func:`hybrid_schedule_ceiling`)
    and the plan is done at its first solid sample after that. A task whose curvatures change
    by amounts more than twice the tolerance apart cannot be done by one bend: its fastest
    plan is the hybrid one (:func:`hybrid_schedule_ceiling`).

    Raises
    ------
    InputError
        For a task that reshapes no segment, or one with a differential part.
    """
    tol = task.tol(robot).curvature_per_m
    s, g = task.start_q, task.target_q
    reshaped = [j for j in (0, 1) if abs(g[3 + j] - s[3 + j]) > tol]
    if not reshaped:
        raise InputError(f"task {task.name!r} reshapes no segment: no heating cycle")
    if differential_step_count(task, robot) is not None:
        raise InputError(f"task {task.name!r} changes its curvatures by amounts more than "
                         f"twice the tolerance apart: no one bend does it (a hybrid plan)")
    n = max(max(1, math.ceil(bend_distance(s[3 + j], g[3 + j], robot, tol)
                             / (curvature_rate_limit(robot, j) * CONTROL_PERIOD_S) - 1e-9))
            for j in reshaped)
    return _cycle_schedule(robot, n)


@functools.lru_cache(maxsize=256)
def _cycle_schedule(robot: Robot, n: int) -> CycleSchedule:
    """The one-cycle plan with a bend of ``n`` steps (:func:`cycle_ceiling`)."""
    seg = _Segment(robot)
    dt = seg.dt
    fresh = NodalFibreThermal(robot)
    melt = seg.run(fresh, "soft", lambda k, m: m.stiffness[0] == "soft")[0]
    last = melt + n - 1  # the bend's last step starts here
    states = seg.run(fresh, "soft", lambda k, m: k >= last, keep=True)[2]
    cut = _earliest(melt - 1, last,
                    lambda c: seg.molten_between(states[c], melt - c, last - c))
    solid = cut + seg.solid_after_cut(states[cut])
    return CycleSchedule(done_s=solid * dt - THERMAL_SLACK_S, bend_steps=n, melt_s=melt * dt,
                         cut_s=cut * dt, solid_s=solid * dt)


@dataclass(frozen=True)
class SequentialSchedule:
    """The plan of :func:`sequential_ceiling`: segment ``first`` reshaped in a whole cycle,
    then the other. Times in seconds from the start, sample times.

    Attributes
    ----------
    done_s : float
        ``b``'s first solid sample after its cut, less the bound's
        :data:`~twosr_mpc.analysis.bounds.THERMAL_SLACK_S`: the ceiling.
    first : int
        Segment ``a``, reshaped first (0 or 1).
    a_steps, b_steps : int
        Steps of each segment's bend.
    melt_a_s, cut_a_s, a_solid_s : float
        ``a``'s first molten sample (its bend starts), its cut and its first solid sample
        after it.
    b_soft_s, b_bend_s, cut_b_s : float
        ``t_b``, the first sample of ``b``'s bend, and ``b``'s cut.
    """

    done_s: float
    first: int
    a_steps: int
    b_steps: int
    melt_a_s: float
    cut_a_s: float
    a_solid_s: float
    b_soft_s: float
    b_bend_s: float
    cut_b_s: float


def sequential_ceiling(task: Task, robot: Robot) -> SequentialSchedule:
    """The least done time of a plan that reshapes both of ``task``'s segments one whole
    cycle after the other, keeping the heater switch bound and the robot file's set-points
    with no margin anywhere (module docstring), over both orders.

    Raises
    ------
    InputError
        For a task that does not reshape both segments.
    """
    tol = task.tol(robot).curvature_per_m
    s, g = task.start_q, task.target_q
    if not all(abs(g[3 + j] - s[3 + j]) > tol for j in (0, 1)):
        raise InputError(f"task {task.name!r} does not reshape both segments: no sequential "
                         f"plan")
    steps = [max(1, math.ceil(bend_distance(s[3 + j], g[3 + j], robot, tol)
                              / (curvature_rate_limit(robot, j) * CONTROL_PERIOD_S) - 1e-9))
             for j in (0, 1)]
    plans = [_sequential_schedule(robot, a, steps[a], steps[1 - a]) for a in (0, 1)]
    return min(plans, key=lambda p: p.done_s)


@functools.lru_cache(maxsize=256)
def _sequential_schedule(robot: Robot, first: int, n_a: int, n_b: int) -> SequentialSchedule:
    """The sequential plan with bends of ``n_a`` and ``n_b`` steps (:func:`sequential_ceiling`)."""
    seg = _Segment(robot)
    dt = seg.dt
    fresh = NodalFibreThermal(robot)
    melt_a = seg.run(fresh, "soft", lambda k, m: m.stiffness[0] == "soft")[0]
    last_a = melt_a + n_a - 1
    a_states = seg.run(fresh, "soft", lambda k, m: k >= last_a, keep=True)[2]
    c_a = _earliest(melt_a - 1, last_a,
                    lambda c: seg.molten_between(a_states[c], melt_a - c, last_a - c))
    a_solid = c_a + seg.solid_after_cut(a_states[c_a])
    warm = seg.run(fresh, "warm", lambda k, m: k >= a_solid, keep=True)[2]
    if any(m.stiffness[0] != "rigid" for m in warm[melt_a:last_a + 1]):
        raise InputError("the warm set-point does not keep the segment solid")

    def melt_after(t_b: int) -> int:
        return t_b + seg.run(warm[t_b], "soft", lambda k, m: m.stiffness[0] == "soft")[0]

    # the latest t_b with b molten by a_solid (melt_after grows with t_b)
    if melt_after(a_solid) <= a_solid:
        t_b = a_solid
    elif melt_after(last_a + 1) > a_solid:
        t_b = last_a + 1  # b cannot be molten by then without melting during a's bend
    else:
        lo, hi = last_a + 1, a_solid  # melt_after(lo) <= a_solid < melt_after(hi)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if melt_after(mid) <= a_solid:
                lo = mid
            else:
                hi = mid
        t_b = lo
    bend_b = max(melt_after(t_b), a_solid)
    last_b = bend_b + n_b - 1
    b_states = seg.run(warm[t_b], "soft", lambda k, m: t_b + k >= last_b, keep=True)[2]
    c_b = _earliest(bend_b - 1, last_b,
                    lambda c: seg.molten_between(b_states[c - t_b], bend_b - c, last_b - c))
    b_solid = c_b + seg.solid_after_cut(b_states[c_b - t_b])
    return SequentialSchedule(
        done_s=b_solid * dt - THERMAL_SLACK_S, first=first, a_steps=n_a, b_steps=n_b,
        melt_a_s=melt_a * dt, cut_a_s=c_a * dt, a_solid_s=a_solid * dt, b_soft_s=t_b * dt,
        b_bend_s=bend_b * dt, cut_b_s=c_b * dt)


def setpoint_ceiling_s(task: Task, robot: Robot) -> float | None:
    """The least time of a plan that keeps the heater switch bound and the robot file's
    set-points for a task that reshapes a segment: :func:`hybrid_schedule_ceiling` for a task
    whose curvature changes are more than twice the tolerance apart (:func:`sequential_ceiling`
    where no hybrid plan is free of self-collision), else :func:`cycle_ceiling`; never below
    the proven bound (the motion, overlapping the heating, can bind only there). ``None`` for
    a task that reshapes no segment."""
    tol = task.tol(robot).curvature_per_m
    if all(abs(task.target_q[3 + j] - task.start_q[3 + j]) <= tol for j in (0, 1)):
        return None
    if differential_step_count(task, robot) is not None:
        if hybrid_orders(task, robot):
            done = hybrid_schedule_ceiling(task, robot).done_s
        else:
            done = sequential_ceiling(task, robot).done_s
    else:
        done = cycle_ceiling(task, robot).done_s
    return max(done, task_time_lower_bound(task, robot).total_s)


def replay(plan: HybridSchedule, robot: Robot) -> dict[str, bool | float]:
    """Simulate ``plan``'s heater requests on both segments of one model, independently of
    the search: whether each constraint holds, and the done time found.

    Returns
    -------
    dict
        ``b_solid_in_single`` (b solid at every start of the single bend), ``both_molten_in_joint``
        (both molten at every start of the joint bend), ``a_molten_in_single`` and ``done_s``
        (the first sample after the cuts with both solid, less the slack).
    """
    dt = CONTROL_PERIOD_S
    a, b = plan.first, 1 - plan.first
    melt_a = round(plan.melt_a_s / dt)
    single = range(melt_a, melt_a + plan.single_steps)
    joint0 = round(plan.joint_s / dt)
    joint = range(joint0, joint0 + plan.joint_steps)
    t_b, c_a, c_b = (round(x / dt) for x in (plan.b_soft_s, plan.cut_a_s, plan.cut_b_s))
    sim = NodalFibreThermal(robot)
    out: dict[str, bool | float] = {"b_solid_in_single": True, "both_molten_in_joint": True,
                                    "a_molten_in_single": True}
    limit = round(HORIZON_S / dt)
    for k in range(limit):
        st = sim.stiffness
        if k in single:
            out["b_solid_in_single"] = bool(out["b_solid_in_single"]) and st[b] == "rigid"
            out["a_molten_in_single"] = bool(out["a_molten_in_single"]) and st[a] == "soft"
        if k in joint:
            out["both_molten_in_joint"] = (bool(out["both_molten_in_joint"])
                                           and st == ("soft", "soft"))
        if k > max(c_a, c_b) and st == ("rigid", "rigid"):
            out["done_s"] = k * dt - THERMAL_SLACK_S
            return out
        sim.step(_requests(robot, a, k, c_a, t_b, c_b), dt)
    out["done_s"] = math.inf
    return out


def _requests(robot: Robot, a: int, k: int, c_a: int, t_b: int, c_b: int) -> list[float]:
    """Both segments' set-points at sample k of a two-segment schedule: ``a`` soft until its
    cut ``c_a``, ``b`` warm until ``t_b``, then soft until its cut ``c_b``, each rigid after."""
    th = robot.thermal
    sp = [0.0, 0.0]
    sp[a] = th.soft_setpoint_c if k < c_a else th.rigid_setpoint_c
    sp[1 - a] = (th.warm_setpoint_c if k < t_b else th.soft_setpoint_c if k < c_b
                 else th.rigid_setpoint_c)
    return sp


def replay_sequential(plan: SequentialSchedule, robot: Robot) -> dict[str, bool | float]:
    """Simulate ``plan``'s heater requests on both segments of one model, independently of
    the search: whether each constraint holds, and the done time found.

    Returns
    -------
    dict
        ``a_bend`` (``a`` molten and ``b`` solid at every start of ``a``'s bend), ``b_bend``
        (``b`` molten and ``a`` solid at every start of ``b``'s) and ``done_s`` (the first
        sample after ``b``'s cut with both solid, less the slack).
    """
    dt = CONTROL_PERIOD_S
    a, b = plan.first, 1 - plan.first
    melt_a, c_a, t_b, bend_b, c_b = (round(x / dt) for x in (
        plan.melt_a_s, plan.cut_a_s, plan.b_soft_s, plan.b_bend_s, plan.cut_b_s))
    sim = NodalFibreThermal(robot)
    out: dict[str, bool | float] = {"a_bend": True, "b_bend": True}
    for k in range(round(HORIZON_S / dt)):
        st = sim.stiffness
        if melt_a <= k < melt_a + plan.a_steps:
            out["a_bend"] = bool(out["a_bend"]) and st[a] == "soft" and st[b] == "rigid"
        if bend_b <= k < bend_b + plan.b_steps:
            out["b_bend"] = bool(out["b_bend"]) and st[b] == "soft" and st[a] == "rigid"
        if k > c_b and st == ("rigid", "rigid"):
            out["done_s"] = k * dt - THERMAL_SLACK_S
            return out
        sim.step(_requests(robot, a, k, c_a, t_b, c_b), dt)
    out["done_s"] = math.inf
    return out
