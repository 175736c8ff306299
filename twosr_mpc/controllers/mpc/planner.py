"""The mixed-integer shrinking-horizon MPC: a heater schedule on top, motion NLPs below.

Each control step (:meth:`MPCPlanner.make_step`):

1. **Read the estimate** (:class:`~twosr_mpc.loop.interfaces.Estimate`): the configuration,
   each segment's stiffness as the estimator decides it (soft only when confidently molten,
   rigid only when confidently solid) and its thermal predictor, a model of the robot at the
   estimated state with the estimator's adapted parameters. The MPC never sees a true melt
   fraction.
2. **Plan the modes** when something changed (first step, a segment's stiffness changed, a
   bend or the driving finished, or every ``replan_period_s``): the delays of each segment from
   its current thermal state (time to stop being solid and to become molten when heated; how long
   it stays molten and when it is solid again after the heater goes off) and the remaining work
   (bending time from the curvature errors and the fastest Case-1 rate under the wheel limit,
   driving time from the pose error) make a
   :class:`~twosr_mpc.controllers.mpc.schedule.ScheduleProblem`
   over the whole remaining task; HiGHS solves it (:class:`ScheduleSolver`, built once).
3. **Move** by the estimated stiffness: both segments solid and the pose off -> the minimum-time
   drive into the tolerances (:class:`~twosr_mpc.controllers.mpc.drive.MinTimeDrive`, a
   free-end-time
   NLP over the whole remaining drive; the robot drives while a segment heats), with the
   tracking NLP as its fall-back; one segment molten, the other solid (it anchors the bend),
   and its curvature off -> a Case-1 bend by that segment's own LU (the body stays still); both
   molten in a joint plan -> a Case-3 bend by both LUs; otherwise the wheels rest. The NLPs
   (:class:`~twosr_mpc.controllers.mpc.motion.MotionPlanner`) are built once per mode and
   warm-started.
4. **Keep the anchor warm**: a solid segment the plan heats while it must still anchor the
   other's bend (or the driving) that comes first is asked for "rigid, kept warm"
   (``Command.warm``, the robot's ``warm_setpoint_c`` below the solidus) until it is free, then
   to melt: a robot that heats faster or melts later than its model never finds its anchor
   part-molten.
5. **Heat a free segment at once**: a solid segment the plan still bends, and heats only
   later, that anchors nothing any more is heated now (:meth:`MPCPlanner._heaters`), molten
   before its bend may start rather than just in time.

A segment the estimator called soft, then transitioning again because the bend asked of it
moved nothing (its retry), stays soft for the step until its heater goes off
(:meth:`MPCPlanner._acting`): the bend is asked for on every step, as greedy does.

**The control step calls no solver.** The mode layer's solve (its thermal predictions, collision
checks and HiGHS) and the motion NLPs are jobs on the loop's worker
(:mod:`~twosr_mpc.controllers.mpc.jobs`; lanes ``"modes"`` and ``"motion"``, one job of each kind
in flight). With free compute a job is done when it is submitted and the step uses it at once.
With compute charged in simulated time (``run(..., realtime=True)``), where its result arrives
some ticks later and every command acts a tick after its estimate
(:class:`~twosr_mpc.loop.interfaces.Timing`):

* the step follows the latest motion plan, sampled at the time its command will act; a motion
  job plans from where the robot will be when its plan starts (the estimate moved on by the
  commands already sent and the held plan's, over the last job's latency and the command
  delay), and its plan takes over at that start; until a motion's first plan is in, the step
  takes the proportional step towards its goal
  (:meth:`~twosr_mpc.controllers.mpc.motion.MotionPlanner.step_toward`, no solve);
* a new schedule takes over when it arrives; while one asked for by a changed state is on its
  way, the heaters keep their requests (the old plan's timing is not the new state's);
* until the task's first schedule arrives (``"waiting"``) the heaters stay off, while the motion
  layer already drives (its lane is another);
* a bend's coast counts the command delay, and the command's ``fallback`` (a tick without a
  fresh command) is the held plan's next input.

What remains in the step is a bounded amount of arithmetic: the decisions on the estimate, a few
evaluations of CasADi Functions (the Jacobian, the wheel matrix), the plan's sample, and the
weighted greedy fall-back's rule when it is in force.

Fall-backs, recorded per step in ``Command.info["planner_status"]``: a schedule that fails or
does not check -> the previous schedule, shifted to now (``"shifted"``); none, or every solve
failing for ``stuck_after_s`` -> the weighted greedy planner's command (``"greedy"``;
:class:`~twosr_mpc.controllers.greedy.WeightedGreedyPlanner`, whose weighted error is the one
the MPC minimises). The motion NLP has its own (previous plan shifted, then a proportional
step); a non-finite input is never sent.
"""

from __future__ import annotations

import functools
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from twosr_mpc.config.params import CONTROL_PERIOD_S, Robot
from twosr_mpc.config.tasks import Task, error_vector
from twosr_mpc.controllers.confidence import DECISION_Z, q_sigma
from twosr_mpc.controllers.greedy import WeightedGreedyPlanner
from twosr_mpc.controllers.mpc.drive import DriveOptions, MinTimeDrive
from twosr_mpc.controllers.mpc.jobs import MODES_LANE, MOTION_LANE, HeldMotion, JobSlot
from twosr_mpc.controllers.mpc.motion import MotionOptions, MotionPlanner
from twosr_mpc.controllers.mpc.schedule import (
    Schedule,
    ScheduleProblem,
    ScheduleSolver,
    check_cycles,
)
from twosr_mpc.errors import InputError, require_number
from twosr_mpc.loop.interfaces import Command, Estimate, Timing
from twosr_mpc.loop.watchdog import MOTION_GOAL
from twosr_mpc.loop.worker import Job
from twosr_mpc.model.case3 import case3_invariant
from twosr_mpc.model.collision import self_collision
from twosr_mpc.model.kinematics import get_kinematics
from twosr_mpc.model.modes import RIGID, RIGID_COLUMNS, curvature_limit
from twosr_mpc.model.thermal import FibreThermal, time_until
from twosr_mpc.model.wheels import wheel_functions

__all__ = ["MPCOptions", "MPCPlanner", "PLANNER_STATUSES"]

#: Values of ``Command.info["planner_status"]``: acting on a schedule of the mode layer (the
#: latest, or the previous one shifted to now when the latest solve failed), the greedy
#: fall-back, or waiting for the first schedule of the task (its solve in flight: the heaters
#: stay off, the motion layer already drives).
PLANNER_STATUSES = ("mpc", "shifted", "greedy", "waiting")

#: The context of a minimum-time drive plan (:class:`~twosr_mpc.controllers.mpc.jobs.HeldMotion`).
_DRIVE = ("drive",)
#: What :meth:`MPCPlanner._result_of` returns for a motion job that raised.
_RAISED = object()

#: Samples along each bend's curvature path when checking it for LU collisions.
_COLLISION_SAMPLES = 25


def _input_mode(v: np.ndarray) -> tuple[int, int]:
    """The mode an input ``[v1, v2, u0, v0, r0]`` of the MPC moves in: rigid when it drives the
    body, else the soft mode of the LU speeds it uses."""
    if v[2:].any():
        return RIGID
    return (1, 1) if v[0] and v[1] else (1, 0) if v[0] else (0, 1)


@dataclass(frozen=True)
class MPCOptions:
    """Tuning of :class:`MPCPlanner`.

    Attributes
    ----------
    replan_period_s : float
        Longest time between two schedule solves.
    energy_weight_s_per_j, switch_cost_s, heater_power_w : float
        The schedule's switching costs: seconds per joule of heater energy (at the assumed
        heater power) and seconds per heater switch.
    pose_margin, curvature_margin : float
        A pose (curvature) error beyond these fractions of the tolerances still needs driving
        (bending); within them it is done. The curvature margin applies to a soft segment; one
        that is not soft is done within the tolerance itself (it cannot change its curvature).
    goal_radius : float
        The motion aims into the ball of this fraction of the tolerances around the goal (the
        ``"reach"`` stage cost): it enters it at speed rather than braking for the goal itself.
        Below ``pose_margin`` and ``curvature_margin``, so that a motion that has entered the
        ball is done.
    nominal_speed_fraction : float
        Fraction of the wheel-speed limit assumed when estimating motion times.
    anchor_margin_s : float
        The time a segment is predicted to stay solid while heating is shortened by this when
        it anchors the other's bend (the true robot may heat faster than its model). 0 by
        default: an anchor the plan heats is kept warm below the solidus until it is free
        (:meth:`MPCPlanner._keep_warm`), so it cannot melt too early.
    stuck_after_s : float
        When every schedule solve has failed for this long, the step falls back to the greedy
        planner (which may run a segment through a second cycle) instead of the shifted plan.
    settle_s : float
        Extra time allowed for each motion to converge.
    prediction_step_s : float
        Step of the thermal predictions behind the delays.
    motion : MotionOptions
        Options of the motion NLPs (``step_s=None``: one NLP step per control period).
    max_cycles : int
        Heating cycles the mode layer may plan per segment (the MPC re-plans after every
        change, so one is enough; more are for studies of the mode layer).
    min_time_drive : bool
        Drive rigidly by the minimum-time NLP
        (:class:`~twosr_mpc.controllers.mpc.drive.MinTimeDrive`),
        with the tracking NLP as its fall-back; ``False``: by the tracking NLP alone.
    drive : DriveOptions
        Options of the minimum-time drive.
    """

    replan_period_s: float = 10.0
    energy_weight_s_per_j: float = 0.01
    switch_cost_s: float = 2.0
    heater_power_w: float = 5.0
    pose_margin: float = 0.5
    curvature_margin: float = 0.9
    goal_radius: float = 0.4
    nominal_speed_fraction: float = 0.7
    anchor_margin_s: float = 0.0
    stuck_after_s: float = 30.0
    settle_s: float = 1.0
    prediction_step_s: float = 0.25
    motion: MotionOptions = MotionOptions(horizon=30, step_s=None, speed_margin=0.999,
                                          stage_cost="reach", accel_limit=True)
    max_cycles: int = 1
    min_time_drive: bool = True
    drive: DriveOptions = DriveOptions()

    def __post_init__(self) -> None:
        for name in ("replan_period_s", "heater_power_w", "settle_s", "prediction_step_s",
                     "stuck_after_s"):
            require_number(getattr(self, name), f"mpc option {name}")
        for name in ("energy_weight_s_per_j", "switch_cost_s", "anchor_margin_s"):
            require_number(getattr(self, name), f"mpc option {name}", strict=False)
        for name in ("pose_margin", "curvature_margin", "nominal_speed_fraction"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0 < v <= 1):
                raise InputError(f"mpc option {name} must be in (0, 1], got {v}")
        check_cycles(self.max_cycles)
        require_number(self.goal_radius, "mpc option goal_radius", strict=False)
        if self.goal_radius >= min(self.pose_margin, self.curvature_margin):
            raise InputError(f"mpc option goal_radius must be below pose_margin and "
                             f"curvature_margin, got {self.goal_radius}")


def _keyed(key: tuple, solve: Callable[[], Schedule | None]) -> tuple[tuple, Schedule | None]:
    """A schedule solve's answer with the state it was solved for."""
    return key, solve()


class MPCPlanner:
    """The mixed-integer MPC as a closed-loop controller (see the module docstring).

    Parameters
    ----------
    robot : Robot
    model : {"exact", "paper"}
        The kinematic model the motion layer predicts with.
    options : MPCOptions, optional
    scheduler : ScheduleSolver, optional
        The mode layer's solver (tests pass one that fails, to exercise the fall-backs).
    dt_s : float, optional
        The control period (s), received from the plant; the motion NLPs step at it unless
        ``options.motion.step_s`` says otherwise.
    """

    name = "mpc"

    def __init__(self, robot: Robot, model: str = "exact", options: MPCOptions | None = None,
                 scheduler: ScheduleSolver | None = None,
                 dt_s: float = CONTROL_PERIOD_S) -> None:
        self.robot = robot
        self.model = model
        self.options = options or MPCOptions()
        self.dt_s = require_number(dt_s, "control period dt_s")
        self.scheduler = scheduler or ScheduleSolver(max_cycles=self.options.max_cycles)
        self.motion = MotionPlanner(robot, model, self.options.motion, dt_s=self.dt_s)
        self.drive = MinTimeDrive(robot, model, self.options.drive, dt_s=self.dt_s)
        # build every NLP now (once per process), not in the first control step that needs it
        if self.options.min_time_drive:
            self.drive.prepare()
        for columns, mode in ((RIGID_COLUMNS, RIGID), ((0,), (1, 0)), ((1,), (0, 1)),
                              ((0, 1), (1, 1))):
            self.motion.prepare(columns, mode)
        self._greedy = WeightedGreedyPlanner(robot, model, dt_s=self.dt_s)
        self._kin = get_kinematics(robot, model)
        self._case3 = case3_invariant(robot, model)
        self._V = wheel_functions(robot)
        self._task: Task | None = None
        self._cold: tuple[tuple[float, float], tuple[float, float]] | None = None
        self._hybrid_memo: dict[int, tuple[float, float, bool]] = {}
        self._free_paths: dict[tuple[float, float, float, float], bool] = {}
        self._timing = Timing()
        self._schedule_slot = JobSlot()
        self._motion_slot = JobSlot()

    # -- state ---------------------------------------------------------------------------------

    def bind(self, timing: Timing) -> None:
        """Run the solves on ``timing.worker`` and sample the plans ``timing.command_delay_s``
        ahead (called by the loop before :meth:`reset`; by default the solves are done at once
        and the command acts at once, see :mod:`~twosr_mpc.controllers.mpc.jobs`).

        Parameters
        ----------
        timing : Timing
        """
        self._timing = timing

    def reset(self, task: Task) -> None:
        """Prepare for a new task: no estimate yet, no schedule, the motion NLPs' warm starts
        and the greedy fall-back reset.

        Parameters
        ----------
        task : Task
            The pose-shape task to plan for.
        """
        self._task = task
        self._x: Estimate | None = None
        self._failing_since: float | None = None
        self._heater = (0, 0)
        self._warm = (False, False)
        self._probing = [False, False]
        self._plan: Schedule | None = None
        self._t_plan = 0.0
        self._t_attempt = 0.0
        self._last_key: tuple | None = None
        self._delay_cache: dict[tuple, tuple] = {}
        self._hybrid_memo = {}
        self._free_paths = {}
        self.motion.reset()
        self.drive.reset()
        self._schedule_slot.clear()
        self._motion_slot.clear()
        self._held: HeldMotion | None = None
        self._upcoming: HeldMotion | None = None  # arrived, to be followed from its start
        self._motion_latency_ticks = 1
        self._drive_rejected = False
        self._t_motion: float | None = None  # when the last motion NLP job was submitted
        self._collected_s = -math.inf  # when the last schedule collected was submitted
        self._cut_seen_s: float | None = None
        self._plan_key: tuple | None = None  # the state the plan in force was solved for
        self._hold_heaters = False
        self._delay_ticks = max(0, round(self._timing.command_delay_s / self.dt_s))
        # the inputs sent, the oldest first: the first is the one acting on the robot now
        self._sent: deque[np.ndarray] = deque([np.zeros(5)] * (self._delay_ticks + 1),
                                              maxlen=self._delay_ticks + 1)
        self._omega = np.zeros(4)
        self._sigma = np.zeros(5)  # the estimate's standard deviations (zero: exact)
        self._q_prev: np.ndarray | None = None
        self._greedy.reset(task)
        self.schedules: list[tuple[float, Schedule]] = []
        #: the worker jobs that raised in this task (each a failed solve), described
        self.job_errors: list[str] = []

    # -- helpers -------------------------------------------------------------------------------

    def _errors(self, q: np.ndarray) -> np.ndarray:
        assert self._task is not None
        return error_vector(q, self._task.target_q)

    def _needs(self, q: np.ndarray, stiffness: tuple[str, str]) -> tuple[tuple[bool, bool], bool]:
        """Which segments still need bending, and whether the pose still needs driving.

        A soft segment at rest is done within ``curvature_margin`` of the tolerance. One being
        bent is judged where it will come to rest if its wheels are stopped now
        (:meth:`_coast`): done once that is within the motion's goal ball (``goal_radius``
        of the tolerance, where the motion aims), or past the target but within the margin;
        but the single bend of a hybrid plan (:meth:`_single_bend`) goes on until the
        curvature difference will rest in the ball, as its goal is the difference: when the two
        changes differ in sign it passes its own target on the way (judged done there, it
        ended on its own target, and the plan fell back to bending one after the other, with
        a whole solidification between the bends).
        A Case-3 bend under way moves both curvatures together (what it keeps stays what it
        is, :class:`~twosr_mpc.model.case3.Case3Invariant`, so the two errors may not both
        fit the ball): it is done for both once both will rest within the margin and their
        mean error within the ball (or past the target), and goes on for both until then.
        A segment that is not soft cannot change its curvature, so an error within the
        tolerance itself is final for it (a heating cycle of some 190 s is never spent on an
        error that already passes).
        On an estimate (the camera) a part at rest is done only with confidence: its error
        plus ``DECISION_Z`` of its standard deviation within the margin (the tolerance, for a
        segment that is not soft); with the exact configuration sigma is zero.
        """
        assert self._task is not None
        tol = self._task.tol(self.robot)
        opt = self.options
        e = self._errors(q)
        sd = DECISION_Z * self._sigma  # a part at rest is done only with this to spare
        coast = self._coast(q)
        margin = tol.curvature_per_m * opt.curvature_margin
        if stiffness == ("soft", "soft") and self._sent[-1][0] and self._sent[-1][1]:
            # a Case-3 bend under way moves both curvatures alike: it is done for both once
            # both will rest within the margin with their mean error in the goal ball (or past
            # it), which centres the two errors, and goes on for both until then (stopped when
            # only one will, the other would need a bend of its own, a whole cycle later)
            rest = e[3:] - coast
            mid, mid_now = float(np.mean(rest)), float(np.mean(e[3:]))
            centred = abs(mid) <= tol.curvature_per_m * opt.goal_radius or mid * mid_now < 0.0
            more = bool(np.any(np.abs(rest) > margin)) or not centred
            bend = [more, more]
        else:
            bend = []
            for j in (0, 1):
                err = e[3 + j]
                if stiffness[j] != "soft":
                    bend.append(bool(abs(err) + sd[3 + j] > tol.curvature_per_m))
                elif coast[j] == 0.0:
                    bend.append(bool(abs(err) + sd[3 + j] > margin))
                else:
                    rest = err - coast[j]
                    past = rest * err < 0.0  # it will come to rest beyond the target
                    limit = margin if past else tol.curvature_per_m * opt.goal_radius
                    need = bool(abs(rest) > limit)
                    if not need and self._single_bend(j, stiffness, e, sd):
                        # a hybrid plan's single bend aims at the curvature difference: when the
                        # two changes differ in sign it passes j's own target on the way there
                        need = bool(abs(self._difference_error(q, e, j) - coast[j])
                                    > tol.curvature_per_m * opt.goal_radius)
                    bend.append(need)
        drive = bool(math.hypot(e[0], e[1]) + max(sd[0], sd[1]) > opt.pose_margin * tol.position_m
                     or abs(e[2]) + sd[2] > opt.pose_margin * tol.orientation_rad)
        return (bend[0], bend[1]), drive

    def _single_bend(self, j: int, stiffness: tuple[str, str], e: np.ndarray,
                     sd: np.ndarray) -> bool:
        """Whether segment j's bend is the single bend of a hybrid plan: the plan's, j soft, and
        the other not soft with a curvature still to change (confidently outside its
        tolerance)."""
        assert self._task is not None
        b = 1 - j
        return (self._plan is not None and self._plan.hybrid == j and stiffness[j] == "soft"
                and stiffness[b] != "soft" and abs(e[3 + b]) + sd[3 + b]
                > self._task.tol(self.robot).curvature_per_m)

    def _difference_error(self, q: np.ndarray, e: np.ndarray, a: int) -> float:
        """How far segment a's curvature is from where the two differ as the target's do, in
        what a Case-3 bend keeps (:class:`~twosr_mpc.model.case3.Case3Invariant`): the exact
        model keeps ``kappa1 - kappa2``, so this is ``e_a - e_b``; the paper's model keeps
        ``phi(kappa1) - phi(kappa2)``."""
        assert self._task is not None
        if self._case3.identity:
            return float(e[3 + a] - e[4 - a])
        t = self._task.target_q
        return self._case3.partner(float(q[4 - a]), float(t[3 + a]), float(t[4 - a])) - float(
            q[3 + a])

    def _coast(self, q: np.ndarray) -> np.ndarray:
        """How far each curvature still moves if the wheels are stopped now (1/m). The motors
        spin down at their acceleration limit, ``n`` control steps from the speed they turn at,
        and the curvatures move on by ``(n - 1) / 2`` steps' worth of the last step's change
        (the plant's rate-limited allocation). The speed is the measured one: the last step's
        measured change of the curvatures over the change the last command asked for, times
        the wheel speeds it asked for (a bend asked of a segment the alloy does not yet let
        move turns no wheel, and one just started turns them slower than asked). A command that
        acts a tick after it was computed (compute charged in simulated time) stops the wheels
        a tick later, and the last step's change was asked for by the command sent then: the
        curvatures move on by a step's change more per tick of delay."""
        v, prev = self._sent[0], self._q_prev
        mode = _input_mode(v)
        if prev is None or mode == RIGID or not v[:2].any():
            return np.zeros(2)
        asked = (self._kin.jacobian(prev, mode) @ v)[3:] * self.dt_s
        moved = q[3:] - prev[3:]
        if not (np.all(np.isfinite(asked)) and np.all(np.isfinite(moved))):
            return np.zeros(2)
        scale = max((min(abs(m / a), 1.0) for m, a in zip(moved, asked, strict=True)
                     if abs(a) > 1e-12), default=0.0)
        step = self.robot.motors.max_wheel_accel_rad_s2 * self.dt_s
        n = math.ceil(scale * float(np.max(np.abs(self._omega))) / step - 0.01)
        coast = moved * max(n - 1, 0) / 2.0
        return coast + moved * self._delay_ticks if self._delay_ticks else coast

    def _bend_time_s(self, q: np.ndarray, j: int, kappa_goal: float | None = None) -> float:
        """Seconds to bend segment j to its target (or to ``kappa_goal``) by its own LU
        (Case 1) at the nominal speed."""
        assert self._task is not None
        target = self._task.target_q[3 + j] if kappa_goal is None else kappa_goal
        mode = (1, 0) if j == 0 else (0, 1)
        speed = self._nominal_speed()
        rates = []
        for kappa in (q[3 + j], target):
            qq = q.copy()
            qq[3 + j] = kappa
            rates.append(abs(float(self._kin.jacobian(qq, mode)[3 + j, j])))
        rate = min(rates) * speed
        if not rate > 0:
            return math.inf
        return abs(target - q[3 + j]) / rate + self.options.settle_s

    def _nominal_speed(self) -> float:
        """The LU speed assumed for motion times (m/s)."""
        return (self.options.nominal_speed_fraction * self.robot.motors.max_wheel_speed_rad_s
                * self.robot.geometry.wheel_radius_m)

    def _drive_time_s(self, q: np.ndarray) -> float:
        """Seconds to drive rigidly to the target pose at the nominal speeds."""
        e = self._errors(q)
        g = self.robot.geometry
        speed = (self.options.nominal_speed_fraction * self.robot.motors.max_wheel_speed_rad_s
                 * g.wheel_radius_m)
        reach = g.middle_link_m / 2 + g.segment_length_m + g.h1_m  # farthest wheel from {b0}
        return max(math.hypot(e[0], e[1]) / speed, abs(e[2]) * reach / speed) + (
            self.options.settle_s)

    def _delays(self, j: int, bend_s: float) -> tuple[float, float, float, float]:
        """(pre, melt, solidify, rigid_in) of segment j from the estimated state, by the
        estimator's predictor."""
        x = self._x
        if x is None or x.predictor is None or x.temperature_c is None or (
                x.melt_fraction is None):
            raise InputError("the estimate has no thermal predictor")
        th = self.robot.thermal
        wait = float(x.soft_wait_s[j])
        key = (j, round(float(x.temperature_c[j]), 1), round(float(x.melt_fraction[j]), 3),
               x.stiffness[j], self._heater[j], round(bend_s, 0), round(wait, 1))
        if key in self._delay_cache:
            return self._delay_cache[key]
        est = x.predictor(j)
        dt = self.options.prediction_step_s
        state = x.stiffness[j]
        sp_heat = np.array([th.soft_setpoint_c, th.soft_setpoint_c])
        sp_cool = np.array([th.rigid_setpoint_c, th.rigid_setpoint_c])
        limit = 10 * (th.melt_time_s + th.solidify_time_s)
        sim = est.copy()
        pre, melt = self._heat_until_molten(sim, j)
        sim.step(sp_heat, max(bend_s, dt))  # heated on through the bend
        after = sim.copy()
        hold = time_until(after, sp_cool, lambda s: s.stiffness[j] != "soft", dt, limit)
        solidify = hold + time_until(after, sp_cool, lambda s: s.stiffness[j] == "rigid", dt,
                                     limit)
        rigid_in = 0.0
        if state != "rigid":
            rigid_in = time_until(est.copy(), sp_cool, lambda s: s.stiffness[j] == "rigid", dt,
                                  limit)
        if state == "rigid":
            pre = max(0.0, pre - self.options.anchor_margin_s)
        if state != "soft":  # the estimator calls it soft only after its dwell
            melt += wait
        out = (pre, melt, solidify, rigid_in)
        self._delay_cache[key] = out
        return out

    def _problem(self, q: np.ndarray, needs_bend: tuple[bool, bool],
                 needs_drive: bool) -> ScheduleProblem:
        b0, b1 = (self._bend_time_s(q, j) if needs_bend[j] else 0.0 for j in (0, 1))
        bend_s = (b0, b1)
        delays = [self._delays(j, bend_s[j]) for j in (0, 1)]
        pick = [(delays[0][i], delays[1][i]) for i in range(4)]
        finite = all(math.isfinite(v) for row in pick for v in row) and all(
            math.isfinite(b) for b in bend_s)
        if not finite:
            raise InputError("a thermal delay or a motion time is unbounded")
        opt = self.options
        drive_s = self._drive_time_s(q) if needs_drive else 0.0
        horizon = 4.0 * (sum(pick[1]) + sum(pick[2]) + sum(pick[3]) + sum(bend_s) + drive_s) + 60
        again = self._cold_delays() if opt.max_cycles > 1 else None
        first = self._safe_first(q) if all(needs_bend) else None
        joint_s = self._joint_time_s(q) if all(needs_bend) else None
        hybrid = self._hybrid_times(q) if all(needs_bend) else (None, None)
        return ScheduleProblem(
            pre=pick[0], melt=pick[1], solidify=pick[2], rigid_in=pick[3],
            heater_now=self._heater, bend_s=bend_s, drive_s=drive_s,
            power_w=opt.heater_power_w, energy_weight_s_per_j=opt.energy_weight_s_per_j,
            switch_cost_s=opt.switch_cost_s, horizon_s=horizon * opt.max_cycles,
            pre_again=None if again is None else again[0],
            melt_again=None if again is None else again[1],
            first=first, joint_s=joint_s, hybrid=hybrid,  # type: ignore[arg-type]
            heat_latched=self._latched("soft"), cool_latched=self._latched("rigid"),
        )

    def _latched(self, settled: str) -> tuple[bool, bool]:
        """The heater latch: per segment, whether its heater is held (on until the segment is
        ``"soft"``, off until it is ``"rigid"``, by the estimate)."""
        assert self._x is not None
        on = settled == "soft"
        return tuple(  # type: ignore[return-value]
            bool(self._heater[j]) == on and self._x.stiffness[j] != settled for j in (0, 1))

    def _joint_target(self, q: np.ndarray) -> np.ndarray | None:
        """The configuration a Case-3 bend aims at, when one does both segments' work: the point
        of its path centred on the target (the two errors equal and opposite; Case 3 keeps
        what :class:`~twosr_mpc.model.case3.Case3Invariant` says, ``kappa1 - kappa2`` in the
        exact model), where the two errors together are within the curvature margin, both
        curvatures within pi / l; ``None`` otherwise."""
        assert self._task is not None
        target = self._task.target_q
        tol = self._task.tol(self.robot).curvature_per_m * self.options.curvature_margin
        goal = q.copy()
        if self._case3.identity:
            e = self._errors(q)
            if abs(e[3] - e[4]) > tol:
                return None
            goal[3:] = q[3:] + 0.5 * (e[3] + e[4])
        else:
            goal[3:] = self._case3.centred(q[3:], target[3:])
            if abs(goal[3] - target[3]) + abs(goal[4] - target[4]) > tol:
                return None
        lim = curvature_limit((1, 1), self.robot.geometry)
        if np.any(np.abs(goal[3:]) > lim) or np.any(np.abs(q[3:]) > lim):
            return None
        if abs(goal[3] - target[3]) > tol or abs(goal[4] - target[4]) > tol:
            return None
        return goal

    def _case3_time_s(self, start: np.ndarray, goal: np.ndarray) -> float | None:
        """Seconds of a Case-3 bend (both LUs at the nominal speed) from ``start`` to ``goal``
        (on one Case-3 path: :class:`~twosr_mpc.model.case3.Case3Invariant`), or ``None``
        when it would run the body into itself or cannot move."""
        if not self._path_free(start, goal):
            return None
        rates = []
        for kappa in (start[3:], goal[3:]):
            qq = start.copy()
            qq[3:] = kappa
            jac = self._kin.jacobian(qq, (1, 1))
            rates.append(float(abs(jac[3, 0]) + abs(jac[3, 1])))
        rate = min(rates) * self._nominal_speed()
        if not rate > 0:
            return None
        return abs(goal[3] - start[3]) / rate + self.options.settle_s

    def _joint_time_s(self, q: np.ndarray) -> float | None:
        """Seconds of a Case-3 bend that does both segments' work, or ``None`` when no such
        bend does (:meth:`_joint_target`)."""
        goal = self._joint_target(q)
        return None if goal is None else self._case3_time_s(q, goal)

    def _path_free(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the straight path from shape a to shape b (curvatures) keeps the body clear
        of itself (:func:`~twosr_mpc.model.collision.self_collision` at
        ``_COLLISION_SAMPLES`` points); remembered for the task, as it depends on the two
        shapes alone (a re-plan while the robot waits asks the same)."""
        key = (float(a[3]), float(a[4]), float(b[3]), float(b[4]))
        free = self._free_paths.get(key)
        if free is None:
            free = not any(self_collision(a + s * (b - a), self.robot) is not None
                           for s in np.linspace(0.0, 1.0, _COLLISION_SAMPLES))
            self._free_paths[key] = free
        return free

    def _hybrid_goal(self, q: np.ndarray, a: int) -> np.ndarray | None:
        """Where segment a's single bend of a hybrid plan ends: kappa_a such that the
        curvatures differ as the target's do, in what Case 3 keeps
        (:meth:`Case3Invariant.partner <twosr_mpc.model.case3.Case3Invariant.partner>`; the
        Case-3 bend after it then reaches the target);
        ``None`` when that configuration or the target is beyond the Case-3 limit pi / l, or the
        single bend would run the body into itself, up to mid or up to the curvature tolerance
        past it."""
        assert self._task is not None
        target, b = self._task.target_q, 1 - a
        mid = q.copy()
        mid[3 + a] = self._case3.partner(float(q[3 + b]), float(target[3 + a]),
                                         float(target[3 + b]))
        lim = curvature_limit((1, 1), self.robot.geometry)
        if np.any(np.abs(mid[3:]) > lim) or np.any(np.abs(target[3:]) > lim):
            return None
        # the check depends on the shape alone: a curvature between one already checked and
        # the same mid lies on a free path (the bend moves only kappa_a, kappa_b is held)
        memo = self._hybrid_memo.get(a)
        if memo is not None and memo[1] == mid[3 + b] and (
                min(memo[0], mid[3 + a]) <= q[3 + a] <= max(memo[0], mid[3 + a])):
            return mid if memo[2] else None
        # the bend ends anywhere within the curvature tolerance of mid (on the estimate; the
        # truth a little further), so the path is checked that far past it too: uniform-053
        # (seed 2, camera) ended 0.4 1/m past a mid at the edge of a collision, and collided
        past = mid.copy()
        past[3 + a] += math.copysign(self._task.tol(self.robot).curvature_per_m,
                                     mid[3 + a] - q[3 + a])
        free = self._path_free(q, mid) and self._path_free(mid, past)
        self._hybrid_memo[a] = (float(q[3 + a]), float(mid[3 + b]), free)
        return mid if free else None

    def _hybrid_times(self, q: np.ndarray) -> tuple[tuple[float, float] | None, ...]:
        """Per segment a: (single bend, Case-3 bend) seconds of a hybrid plan that bends a
        first (:meth:`_hybrid_goal`), or ``None``."""
        assert self._task is not None
        out: list[tuple[float, float] | None] = []
        for a in (0, 1):
            mid = self._hybrid_goal(q, a)
            joint = None
            if mid is not None:
                end = mid.copy()
                end[3:] = self._task.target_q[3:]
                joint = self._case3_time_s(mid, end)
            diff = self._bend_time_s(q, a, float(mid[3 + a])) if mid is not None else math.inf
            out.append((diff, joint) if joint is not None and math.isfinite(diff) else None)
        return tuple(out)

    def _safe_first(self, q: np.ndarray) -> int | None:
        """The segment to bend first when bending one and then the other (each along its own
        curvature, the other held) runs the body into itself
        (:func:`~twosr_mpc.model.collision.self_collision`) in one order but not in the other;
        ``None`` when both orders are free (or both collide: the plant will stop it)."""
        assert self._task is not None
        target = self._task.target_q
        free = []
        for j in (0, 1):  # j first, then the other
            mid = q.copy()
            mid[3 + j] = target[3 + j]
            end = mid.copy()
            end[4 - j] = target[4 - j]
            free.append(self._path_free(q, mid) and self._path_free(mid, end))
        return free.index(True) if free.count(True) == 1 else None

    def _cold_delays(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """(pre, melt) of heating a segment at the room temperature: upper bounds for a later
        cycle, which starts from a segment just solid and warmer."""
        if self._cold is None:
            model = self.robot if self._x is None or self._x.predictor is None else (
                self._x.predictor().robot)
            (p0, m0), (p1, m1) = (self._heat_until_molten(FibreThermal(model), j)
                                  for j in (0, 1))
            self._cold = ((p0, p1), (m0, m1))
        return self._cold

    def _heat_until_molten(self, sim: FibreThermal, j: int) -> tuple[float, float]:
        """Heat segment j of sim (in place) until molten: (time it stays solid, time to be
        molten), 0 for the first when it is not solid now."""
        th = self.robot.thermal
        sp_heat = np.array([th.soft_setpoint_c, th.soft_setpoint_c])
        limit = 10 * (th.melt_time_s + th.solidify_time_s)
        dt = self.options.prediction_step_s
        pre = 0.0 if sim.stiffness[j] != "rigid" else time_until(
            sim, sp_heat, lambda s: s.stiffness[j] != "rigid", dt, limit)
        return pre, pre + time_until(sim, sp_heat, lambda s: s.stiffness[j] == "soft", dt, limit)

    def _goal_radius(self, parts: tuple[str, ...]) -> float:
        """The motion's goal radius in the robot's weighted units (one over its tolerances):
        ``goal_radius`` of the task's tolerances, for the tightest of the parts named."""
        assert self._task is not None
        tol, unit = self._task.tol(self.robot), self.robot.tolerances
        return self.options.goal_radius * min(getattr(tol, a) / getattr(unit, a) for a in parts)

    def _result_of(self, job: Job, failed: Any) -> Any:
        """A collected job's result, or ``failed`` when the job raised: a job that raises is a
        failed solve, recorded in :attr:`job_errors`, never a crash."""
        try:
            return job.result()
        except Exception as exc:
            rec = job.record
            self.job_errors.append(f"{rec.name} at {rec.submitted_s:.2f} s: "
                                   f"{type(exc).__name__}: {exc}")
            return failed

    def _collect_motion(self, y: Estimate) -> None:
        """Take the motion job in flight once it is ready: its plan is followed from when it
        starts (at once with free compute; a rejected minimum-time drive, None, sends the next
        rigid step to the tracking NLP)."""
        job = self._motion_slot.collect(y.t_s)
        if job is None:
            return
        rec = job.record
        self._motion_latency_ticks = max(1, round((rec.ready_s - rec.submitted_s) / self.dt_s))
        held = self._result_of(job, _RAISED)
        if held is _RAISED:  # no new plan; a drive falls back to the tracking NLP
            self._drive_rejected = rec.name == "drive"
            return
        if held is None:
            self._drive_rejected = True
        else:
            self._upcoming = held

    def _sample(self, y: Estimate, kinds: tuple[tuple, ...],
                interim: Callable[[np.ndarray], np.ndarray] | None = None
                ) -> tuple[np.ndarray, HeldMotion | None]:
        """The held plan's input when the command will act (the estimate's time plus the
        command delay), if the plan is of one of the contexts ``kinds``; else, while the first
        plan of the motion is being solved (compute charged), the ``interim`` rule's step from
        the estimate (the proportional step towards the goal), or rest. A plan that arrived
        before its start takes over at its start."""
        t_act = y.t_s + self._timing.command_delay_s
        if self._upcoming is not None and self._upcoming.t0_s <= t_act + 1e-9:
            self._held, self._upcoming = self._upcoming, None
        held = self._held
        if held is None or held.context not in kinds:
            if interim is not None and self._delay_ticks:
                return interim(np.asarray(y.q, dtype=float)), None
            return np.zeros(5), None
        return held.v_at(t_act), held

    def _motion_free(self) -> bool:
        """Whether a motion solve may be submitted: none in flight and none waiting to start."""
        return self._motion_slot.free and self._upcoming is None

    def _start(self, y: Estimate, kinds: tuple[tuple, ...]
               ) -> tuple[float, list[np.ndarray | None]]:
        """When a motion plan submitted now starts to act, and the inputs that act on the robot
        until then (from which the job predicts where it starts): with free compute now and
        none; with compute charged, the commands already sent, then the held plan's, until
        the plan is ready (as long as the last motion job took) and its first command acts
        (the command delay); None where no plan of the motion is held (the interim rule's
        step acts then)."""
        d = self._delay_ticks
        if not d:
            return y.t_s, []
        ticks = d + self._motion_latency_ticks
        held = self._held if self._held is not None and self._held.context in kinds else None
        inputs: list[np.ndarray | None] = []
        for i in range(ticks):
            if i < d:
                inputs.append(np.array(self._sent[1 + i], dtype=float))
            else:
                inputs.append(held.v_at(y.t_s + i * self.dt_s) if held is not None else None)
        return y.t_s + ticks * self.dt_s, inputs

    def _predict(self, q: np.ndarray, inputs: list[np.ndarray | None],
                 interim: Callable[[np.ndarray], np.ndarray] | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """The configuration after ``inputs`` (one control period each, in the mode each moves
        in; None: the ``interim`` rule's step from there, or rest) and the wheel speeds of the
        last: where and how a plan that starts after them starts (q itself, and the wheel
        speeds asked now, when there are none)."""
        if not inputs:
            return q.copy(), self._omega.copy()
        out = q.copy()
        last = np.zeros(5)
        for given in inputs:
            v = given if given is not None else (
                interim(out) if interim is not None else np.zeros(5))
            last = v
            if v.any() and np.all(np.isfinite(v)):
                nxt = np.asarray(self._kin.step(out, list(_input_mode(v)), v, self.dt_s),
                                 dtype=float).ravel()
                if np.all(np.isfinite(nxt)):
                    out = nxt
        omega = (np.asarray(self._V(out, _input_mode(last))) @ last if last.any()
                 else np.zeros(4))
        return out, omega if np.all(np.isfinite(omega)) else np.zeros(4)

    def _motion(self, y: Estimate, q: np.ndarray,
                goal: np.ndarray | Callable[[np.ndarray], np.ndarray],
                columns: tuple[int, ...], mode: tuple[int, int]
                ) -> tuple[np.ndarray, HeldMotion | None]:
        """The motion NLP's input: re-solved once per NLP step, its plan followed in between
        (the NLP is discretised at ``motion.step_s``, by default the control period), and its
        first input kept while nothing it depends on changed (a bend the alloy does not yet
        let move: the same configuration, goal and wheel speeds give the same problem). The
        solve is a job on the worker's motion lane, one at a time: until its plan starts the
        plan before it is followed (a rigid step may follow a drive plan)."""
        context = (columns, mode)
        kinds = (context, _DRIVE) if mode == RIGID else (context,)
        step = self.motion.options.step
        interim = None if callable(goal) else functools.partial(
            self._toward, np.array(goal, dtype=float), columns, mode)
        self._collect_motion(y)
        held = self._held
        solve = True
        if held is not None and held.context == context and not self._delay_ticks:
            assert not callable(goal)
            if y.t_s - held.t0_s < step - 1e-9:
                solve = False
            elif held.same_problem(context, q, goal, self._omega):
                self._held = replace(held, t0_s=y.t_s)  # the same problem, solved now
                solve = False
        if solve and self._motion_free():
            parts = (("position_m", "orientation_rad") if mode == RIGID
                     else ("curvature_per_m",))
            t0, inputs = self._start(y, kinds)
            shift = None if self._t_motion is None or not self._delay_ticks else max(
                0.0, t0 - self._t_motion)  # a shorter latency may start it before the last
            self._t_motion = t0
            job = functools.partial(self._motion_job, t0, q.copy(), inputs,
                                    goal if callable(goal) else np.array(goal, dtype=float),
                                    context, self._goal_radius(parts), shift, interim)
            self._motion_slot.submit(self._timing.worker, MOTION_LANE, y.t_s, job, "motion")
            self._collect_motion(y)
        return self._sample(y, kinds, interim)

    def _toward(self, goal: np.ndarray, columns: tuple[int, ...], mode: tuple[int, int],
                q: np.ndarray) -> np.ndarray:
        """The interim rule of a motion with no plan yet: the proportional step from q towards
        the goal (its curvatures kept for a rigid drive)."""
        return self.motion.step_toward(q, goal, columns, mode)

    def _motion_job(self, t0_s: float, q: np.ndarray, inputs: list[np.ndarray | None],
                    goal: np.ndarray | Callable[[np.ndarray], np.ndarray], context: tuple,
                    radius: float, shift_s: float | None,
                    interim: Callable[[np.ndarray], np.ndarray] | None) -> HeldMotion:
        """A motion NLP solve from where the robot will be at ``t0_s`` (a worker job; a goal
        given as a function is computed from there)."""
        columns, mode = context
        start, omega = self._predict(q, inputs, interim)
        if callable(goal):
            goal = goal(start)
        plan = self.motion.plan(start, goal, columns, mode, omega, radius, shift_s=shift_s)
        return HeldMotion(context, t0_s, plan, self.motion.options.step, start, goal, omega)

    def _drive_job(self, t0_s: float, q: np.ndarray, inputs: list[np.ndarray | None],
                   target: np.ndarray, radius: float) -> HeldMotion | None:
        """A minimum-time drive solve from where the robot will be at ``t0_s`` (a worker
        job); None when rejected."""
        start, omega = self._predict(q, inputs, self._drive_interim)
        plan = self.drive.plan(t0_s, start, target, radius, omega, self.motion.options.shift)
        if plan is None:
            return None
        return HeldMotion(_DRIVE, t0_s, plan, self.motion.options.step, start, target, omega)

    def _drive_input(self, y: Estimate, q: np.ndarray) -> tuple[np.ndarray, HeldMotion | None]:
        """The rigid drive's input: the minimum-time drive re-solved whenever the motion lane
        is free, its latest plan followed meanwhile; after a rejected drive, one step of the
        tracking NLP."""
        assert self._task is not None
        target = self._task.target_q
        kinds = (_DRIVE, (RIGID_COLUMNS, RIGID))
        self._collect_motion(y)
        if self._motion_free() and not self._drive_rejected:
            radius = self._goal_radius(("position_m", "orientation_rad"))
            t0, inputs = self._start(y, kinds)
            job = functools.partial(self._drive_job, t0, q.copy(), inputs, target, radius)
            self._motion_slot.submit(self._timing.worker, MOTION_LANE, y.t_s, job, "drive")
            self._collect_motion(y)
        if self._drive_rejected:
            self._drive_rejected = False
            return self._motion(y, q, np.r_[target[:3], q[3:]], RIGID_COLUMNS, RIGID)
        return self._sample(y, kinds, self._drive_interim)

    def _drive_interim(self, q: np.ndarray) -> np.ndarray:
        """The interim rule of a drive with no plan yet: the proportional rigid step from q
        towards the target pose."""
        assert self._task is not None
        return self.motion.step_toward(q, np.r_[self._task.target_q[:3], q[3:]], RIGID_COLUMNS,
                                       RIGID)

    def _bending(self, x: Estimate, needs_bend: tuple[bool, bool]) -> tuple[int, ...]:
        """The segments a bend now works on: one molten beside a solid one (its own LU bends it),
        or both molten in a joint or hybrid plan (Case 3); ``()`` when nothing may bend, or when
        the plan bends the molten one together with the other, not yet molten (a joint plan, or
        a hybrid one whose single bend is the other's or done): it waits for the other."""
        s0, s1 = x.stiffness
        plan = self._plan
        if s0 == "soft" and s1 == "soft":
            together = plan is not None and (plan.joint or plan.hybrid is not None)
            return (0, 1) if together and any(needs_bend) else ()
        for j in (0, 1):
            if x.stiffness[j] == "soft" and x.stiffness[1 - j] == "rigid" and needs_bend[j]:
                if plan is not None and needs_bend[1 - j] and (plan.joint
                                                               or plan.hybrid == 1 - j):
                    # j's bend is Case 3 with the other (or follows the other's single bend):
                    # bent alone now it would leave the other a bend that needs j solid again
                    return ()
                return (j,)
        return ()

    def _move(self, q: np.ndarray, y: Estimate, needs_bend: tuple[bool, bool],
              needs_drive: bool) -> tuple[np.ndarray, np.ndarray | None, HeldMotion | None]:
        """The input of the step, the goal of the motion (a configuration with NaN for the
        coordinates it does not aim at; None at rest), which the loop's progress watchdog
        measures the motion by (a hybrid plan's single bend takes a curvature away from the
        task's target), and the plan the input was sampled from (None at rest)."""
        assert self._task is not None
        target = self._task.target_q
        s0, s1 = y.stiffness
        if s0 == "rigid" and s1 == "rigid" and needs_drive:
            pose = np.r_[target[:3], np.nan, np.nan]
            if self.options.min_time_drive:
                return self._with_goal(self._drive_input(y, q), pose)
            return self._with_goal(
                self._motion(y, q, np.r_[target[:3], q[3:]], RIGID_COLUMNS, RIGID), pose)
        self.drive.reset()
        bending = self._bending(y, needs_bend)
        if len(bending) == 2:
            goal = self._joint_target(q)
            if goal is not None:
                return self._with_goal(self._motion(y, q, goal, (0, 1), (1, 1)),
                                       np.r_[np.nan, np.nan, np.nan, goal[3:]])
        elif bending:
            j = bending[0]
            mode = (1, 0) if j == 0 else (0, 1)
            hybrid = self._plan is not None and self._plan.hybrid == j
            if self._delay_ticks:  # the goal's collision check is the job's, from its start
                v, held = self._motion(y, q, functools.partial(self._bend_goal, j, hybrid),
                                       (j,), mode)
                goal = held.goal if held is not None else self._bend_goal(j, False, q)
            else:
                goal = self._bend_goal(j, hybrid, q)
                v, held = self._motion(y, q, goal, (j,), mode)
            aimed = np.full(5, np.nan)
            aimed[3 + j] = goal[3 + j]
            return v, aimed, held
        self._held = self._upcoming = None
        return np.zeros(5), None, None

    def _bend_goal(self, j: int, hybrid: bool, q: np.ndarray) -> np.ndarray:
        """Where segment j's own bend from q aims: its target curvature within the mode's
        limit, or, for the single bend of a hybrid plan, only the curvature difference
        (:meth:`_hybrid_goal`, when its path is free)."""
        assert self._task is not None
        mode = (1, 0) if j == 0 else (0, 1)
        goal = q.copy()
        lim = curvature_limit(mode, self.robot.geometry)
        goal[3 + j] = float(np.clip(self._task.target_q[3 + j], -lim, lim))
        if hybrid:
            mid = self._hybrid_goal(q, j)
            if mid is not None:
                goal = mid
        return goal

    @staticmethod
    def _with_goal(sampled: tuple[np.ndarray, HeldMotion | None], goal: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray | None, HeldMotion | None]:
        v, held = sampled
        return v, goal, held

    def _solve_schedule(self, q: np.ndarray, needs_bend: tuple[bool, bool],
                        needs_drive: bool) -> Schedule | None:
        """The mode layer's solve from the estimate now (a worker job); None when it failed."""
        try:
            return self.scheduler.solve(self._problem(q, needs_bend, needs_drive))
        except InputError:
            return None

    def _request_schedule(self, x: Estimate, q: np.ndarray, needs_bend: tuple[bool, bool],
                          needs_drive: bool, key: tuple) -> None:
        """Hand the mode layer's solve from now to the worker's modes lane."""
        self._t_attempt = x.t_s
        self._last_key = key
        job = functools.partial(self._solve_schedule, q.copy(), needs_bend, needs_drive)
        self._schedule_slot.submit(self._timing.worker, MODES_LANE, x.t_s,
                                   functools.partial(_keyed, key, job), "schedule")

    def _collect_schedule(self, x: Estimate) -> str | None:
        """Take the schedule solve in flight once it is ready (its timeline starts at the
        estimate it was solved from); the planner status of its outcome, None when none was
        ready."""
        job = self._schedule_slot.collect(x.t_s)
        if job is None:
            return None
        t_solved = job.record.submitted_s
        self._collected_s = t_solved
        key, schedule = self._result_of(job, (None, None))
        if schedule is not None:
            self._plan, self._t_plan, self._plan_key = schedule, t_solved, key
            self.schedules.append((t_solved, schedule))
            self._failing_since = None
            return "mpc"
        if self._failing_since is None:
            self._failing_since = t_solved
        if x.t_s - self._failing_since >= self.options.stuck_after_s:
            self._plan = None  # no schedule for this long: the state has no plan of the mode
            return "greedy"    # layer's (e.g. both molten with no Case-3 bend to do): fall back
        return "shifted" if self._plan is not None else "greedy"

    def _mode_layer(self, x: Estimate, q: np.ndarray, needs_bend: tuple[bool, bool],
                    needs_drive: bool, key: tuple, due: bool) -> str:
        """Collect a schedule that is ready, ask for a new one when due (and none is in
        flight); the planner status of the step."""
        arrived = self._collect_schedule(x)
        if due and self._schedule_slot.free:
            self._request_schedule(x, q, needs_bend, needs_drive, key)
            now = self._collect_schedule(x)  # at once with free compute
            arrived = now if now is not None else arrived
        if arrived is not None:
            return arrived
        if self._plan is not None:
            return "mpc"
        return ("waiting" if not self._schedule_slot.free and self._failing_since is None
                else "greedy")

    def _keep_heat(self, x: Estimate, q: np.ndarray, heater: list[int],
                   needs_bend: tuple[bool, bool], needs_drive: bool, key: tuple,
                   status: str) -> tuple[list[int], str]:
        """A heater the plan would switch off while its segment still needs bending (the plan's
        timeline ran ahead of the robot): plan afresh from now before switching it off, and
        keep it on until that plan is in (heaters changed in place); the step's status."""
        cut = [j for j in (0, 1) if self._heater[j] and not heater[j] and needs_bend[j]]
        if not cut:
            self._cut_seen_s = None
            return heater, status
        if self._cut_seen_s is None:
            self._cut_seen_s = x.t_s
        if self._collected_s < self._cut_seen_s and self._schedule_slot.free:
            self._request_schedule(x, q, needs_bend, needs_drive, key)
            got = self._collect_schedule(x)  # at once with free compute
            if got is not None:
                status = got
                if status == "greedy":
                    return heater, status
                heater = self._heaters(x, q, needs_bend, needs_drive)
        if self._collected_s < self._cut_seen_s:  # the new plan is on its way
            for j in cut:
                heater[j] = 1
        else:
            self._cut_seen_s = None
        return heater, status

    def _heaters(self, x: Estimate, q: np.ndarray, needs_bend: tuple[bool, bool],
                 needs_drive: bool) -> list[int]:
        """The heater requests of the plan now, a segment free to melt heated at once, a
        segment being bent kept hot, and the latch (a heater switches only once its segment
        has settled: on until confidently molten, off until confidently solid).

        A solid segment the plan still bends, whose heater it turns on later, and which
        anchors nothing any more (:meth:`_anchoring`) is heated now: the plan times it to be
        molten just as its bend may start, and the robot's melt may be later than predicted;
        held molten longer it costs a few joules, and its alloy solidifies no slower after
        the bend (the heater's overshoot has settled)."""
        assert self._plan is not None
        plan = self._plan
        heater = list(plan.heater(x.t_s - self._t_plan))
        anchor = self._anchoring(q, needs_bend, needs_drive)
        for s in (0, 1):
            if (not heater[s] and plan.cycle[s] and needs_bend[s] and not anchor[s]
                    and x.stiffness[s] == "rigid"):
                heater[s] = 1
        for j in self._bending(x, needs_bend):  # a segment being bent keeps its heat until done
            heater[j] = 1
        heat, cool = self._latched("soft"), self._latched("rigid")
        for j in (0, 1):
            if heat[j]:
                heater[j] = 1
            if cool[j]:
                heater[j] = 0
        return heater

    def _anchoring(self, q: np.ndarray, needs_bend: tuple[bool, bool],
                   needs_drive: bool) -> tuple[bool, bool]:
        """Per segment s: whether the plan still needs it solid, whatever its heater does: it
        anchors a bend of the other that comes first (the other's own bend in a plan that bends
        one after the other, or the other's single bend of a hybrid plan, until the curvatures
        differ as the target's do), or the body still drives before s's cycle."""
        plan = self._plan
        if plan is None:
            return (False, False)
        assert self._task is not None
        out = [False, False]
        for s in (0, 1):
            o = 1 - s
            if needs_bend[o] and not plan.joint:
                if plan.hybrid == o:
                    e = self._errors(q)
                    tol = self._task.tol(self.robot).curvature_per_m
                    out[s] = abs(self._difference_error(q, e, o)) > (
                        tol * self.options.curvature_margin)
                elif plan.hybrid is None:
                    out[s] = plan.cycle[o] and plan.first == o
            if needs_drive and plan.cycle[s] and plan.drive_before[s][0]:
                out[s] = True
        return (out[0], out[1])

    def _keep_warm(self, x: Estimate, q: np.ndarray, heater: list[int],
                   needs_bend: tuple[bool, bool], needs_drive: bool) -> tuple[bool, bool]:
        """Which segments to keep warm below the solidus (``Command.warm``), in place of the
        soft request of ``heater`` (changed in place): a solid segment whose heater the plan
        turns on while it must still anchor (:meth:`_anchoring`) heats only to the warm
        set-point, so a robot that heats faster, or a bend that comes later, than predicted
        never finds its anchor part-molten; it is asked to melt once it is free. One kept warm
        stays warm, not cooled, while the plan still runs a cycle of it. A soft request already
        in force is never taken back (that would be two more heater switches)."""
        plan = self._plan
        anchor = self._anchoring(q, needs_bend, needs_drive)
        warm = [False, False]
        for s in (0, 1):
            if x.stiffness[s] != "rigid" or self._heater[s]:
                continue
            if heater[s] and anchor[s]:
                heater[s] = 0
                warm[s] = True
            elif not heater[s] and self._warm[s] and plan is not None and plan.cycle[s]:
                warm[s] = True
        return (warm[0], warm[1])

    def _acting(self, x: Estimate) -> Estimate:
        """The estimate the step plans and moves by: a segment the estimator called soft while
        its heater was on, and then transitioning again because the bend asked of it moved
        nothing (the estimator's retry,
        :attr:`~twosr_mpc.estimators.sensor.SensorOptions.retry_s`), stays soft until its
        heater goes off or it is rigid, as the greedy planners keep their chosen mode while a
        segment transitions. The bend is asked for on every step, so it starts on the first
        step the alloy lets it, not at the next retry, and the heater goes off as soon as the
        bend is done; the robot moves only when the alloy is molten, and the estimator's own
        checks (and the loop's watchdog) still see the segment transitioning."""
        for j in (0, 1):
            if x.stiffness[j] == "soft" and self._heater[j]:
                self._probing[j] = True
            elif x.stiffness[j] == "rigid" or not self._heater[j]:
                self._probing[j] = False
        if not any(p and s == "transitioning" for p, s in zip(self._probing, x.stiffness,
                                                              strict=True)):
            return x
        s0, s1 = ("soft" if p and s == "transitioning" else s
                  for p, s in zip(self._probing, x.stiffness, strict=True))
        return replace(x, stiffness=(s0, s1))

    # -- the step ------------------------------------------------------------------------------

    def make_step(self, x: Estimate) -> Command:
        """One MPC step from the latest estimate (plan the modes when due, move; see the module
        docstring).

        Parameters
        ----------
        x : Estimate
            The estimator's view: time, configuration, each segment's stiffness with its
            margins, and the thermal predictor.

        Returns
        -------
        Command
            Heater requests as the stiffness and the input ``[v1, v2, u0, v0, r0]`` (never
            non-finite); ``info["planner_status"]`` is one of :data:`PLANNER_STATUSES`.
        """
        if self._task is None:
            raise RuntimeError("MPCPlanner.make_step called before reset(task)")
        x = self._acting(x)
        self._x = x
        q = np.asarray(x.q, dtype=float)
        self._sigma = q_sigma(x.q_covariance)
        needs_bend, needs_drive = self._needs(q, x.stiffness)
        key = (x.stiffness, needs_bend, needs_drive)
        due = (self._last_key is None or key != self._last_key
               or x.t_s - self._t_attempt >= self.options.replan_period_s)
        status = self._mode_layer(x, q, needs_bend, needs_drive, key, due)
        if status not in ("greedy", "waiting"):
            heater = self._heaters(x, q, needs_bend, needs_drive)
            heater, status = self._keep_heat(x, q, heater, needs_bend, needs_drive, key, status)
            if not self._schedule_slot.free and key != self._plan_key:
                # the state changed since the plan in force and its new plan is on its way:
                # the old plan's heater timing is not this state's, so no heater switches
                heater = list(self._heater)
                self._hold_heaters = True
        if status == "greedy":
            u = self._greedy.make_step(x)
            self._heater = (int(u.sigma[0]), int(u.sigma[1]))
            self._warm = (False, False)
            self._q_prev = q
            self._sent.append(np.zeros(5))  # its bends end by greedy's own rule
            return Command(u.sigma, u.v, u.status, {"planner_status": "greedy"})
        if status != "waiting":  # until the first schedule the heaters stay as they are
            if not self._hold_heaters:
                self._warm = self._keep_warm(x, q, heater, needs_bend, needs_drive)
            self._hold_heaters = False
            self._heater = (heater[0], heater[1])
        v, goal, held = self._move(q, x, needs_bend, needs_drive)
        if not np.all(np.isfinite(v)):
            v = np.zeros(5)
        # the wheel speeds this asks for (what the motors will be turning at the next step)
        if v.any():
            omega = np.asarray(self._V(q, _input_mode(v))) @ v
            self._omega = omega if np.all(np.isfinite(omega)) else np.zeros(4)
        else:  # at rest (most steps: the segments heat or cool)
            self._omega = np.zeros(4)
        self._q_prev = q
        self._sent.append(v)
        info: dict = {"planner_status": status}
        if goal is not None:
            info[MOTION_GOAL] = goal
        fallback = None
        if held is not None:
            t_act = x.t_s + self._timing.command_delay_s
            info["plan_age_s"] = held.age_s(t_act)
            if self._delay_ticks:  # a tick without a fresh command: the plan's next input
                v_next = held.v_at(t_act + self.dt_s)
                fallback = Command(self._heater, v_next if np.all(np.isfinite(v_next))
                                   else np.zeros(5), info=dict(info), warm=self._warm)
        return Command(self._heater, v, info=info, warm=self._warm, fallback=fallback)
