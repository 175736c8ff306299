"""The closed loop: the only place where time advances.

::

    x = estimator.reset(task, plant.reset(task.start_q))
    while not done:
        u = controller.make_step(x)
        y = plant.make_step(u)
        x = estimator.make_step(u, y)

A task succeeds when the true configuration is within tolerance and both segments are truly
rigid (the shape locked): the plant's truth scores, the estimate only steers. The interfaces are
in :mod:`twosr_mpc.loop.interfaces`; this module knows no concrete plant, controller or
estimator.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from twosr_mpc.config.params import Robot
from twosr_mpc.config.tasks import Task, error_vector, task_error, wrap_angle
from twosr_mpc.config.variation import variation_values
from twosr_mpc.errors import require_number
from twosr_mpc.estimators import default_estimator
from twosr_mpc.loop.interfaces import Command, Controller, Estimate, Estimator, Plant, Timing
from twosr_mpc.loop.result import RunResult
from twosr_mpc.loop.watchdog import MOTION_GOAL, ProgressWatchdog, WatchdogOptions
from twosr_mpc.loop.worker import InlineWorker, SimulatedWorker, Worker, lane_summary
from twosr_mpc.model.modes import motion_mode
from twosr_mpc.model.wheels import wheel_functions

__all__ = ["run", "MAX_TIME_S", "DEFAULT_MAX_TIME_S"]


#: Longest simulated time of one task that may be asked for (s): a day, 4.3 million control
#: periods of the default plant, where the shipped tasks take minutes; beyond it a time limit is
#: a typo.
MAX_TIME_S = 86400.0

#: The simulated time limit of one task when none is given (s): that of ``twosr-mpc solve`` and
#: of every bench run.
DEFAULT_MAX_TIME_S = 3600.0
#: A motion goal is told from the next by its coordinates rounded to this many digits (m, rad,
#: 1/m): a Case-3 goal, computed from the kept curvature difference, drifts by far less.
_GOAL_DIGITS = 3


def _commanded_peak(robot: Robot, x: Estimate, v: np.ndarray) -> float:
    """The fastest wheel speed (rad/s) the command asks for in the estimated stiffness state."""
    mode, columns = motion_mode(x.stiffness)
    if not columns:
        return 0.0
    allowed = np.zeros(5)
    allowed[columns] = np.asarray(v, dtype=float)[columns]
    if not allowed.any():
        return 0.0
    omega = np.asarray(wheel_functions(robot)(x.q, mode)) @ allowed
    return float(np.max(np.abs(omega))) if np.all(np.isfinite(omega)) else 0.0


def _motion_goal(u: Command, q: np.ndarray, target: np.ndarray
                 ) -> tuple[np.ndarray, tuple | None]:
    """What the watchdog measures progress to: the goal the command names
    (``info[MOTION_GOAL]``, its NaN coordinates taken from ``q``: no error there) and a key of
    it, or the task's target and None."""
    named = u.info.get(MOTION_GOAL)
    if named is None:
        return target, None
    goal = np.asarray(named, dtype=float)
    if goal.shape != (5,):
        return target, None
    aimed = np.isfinite(goal)
    key = tuple(round(float(g), _GOAL_DIGITS) if a else None
                for g, a in zip(goal, aimed, strict=True))
    return np.where(aimed, goal, q), key


def _weighted_error(robot: Robot, q: np.ndarray, target: np.ndarray) -> float:
    return float(np.linalg.norm(np.asarray(robot.weights) * error_vector(q, target)))


def _estimation_error(q_hat: np.ndarray, q: np.ndarray) -> tuple[float, float, float]:
    """How far the estimate is from the truth: position (Euclidean), heading (wrapped), the
    larger curvature error."""
    e = task_error(q_hat, q)
    return (e.position_m, e.orientation_rad, e.curvature_per_m)


def _estimation_summary(errors: list[tuple[float, float, float]]) -> dict[str, dict[str, float]]:
    """The estimate's RMS error over the run and its error at the end, per kind of
    coordinate."""
    arr = np.asarray(errors, dtype=float)
    names = ("position_m", "orientation_rad", "curvature_per_m")
    rms = np.sqrt(np.mean(arr**2, axis=0))
    return {"rms": {k: float(v) for k, v in zip(names, rms, strict=True)},
            "final": {k: float(v) for k, v in zip(names, arr[-1], strict=True)}}


def _within_3_sigma(x: Estimate, q: np.ndarray) -> np.ndarray | None:
    """Per coordinate, whether the truth q lies within 3 standard deviations of the estimate
    (None when the estimate has no covariance: the exact configuration)."""
    if x.q_covariance is None:
        return None
    e = np.asarray(q, dtype=float) - np.asarray(x.q, dtype=float)
    e[2] = wrap_angle(float(e[2]))
    sd = np.sqrt(np.clip(np.diag(np.asarray(x.q_covariance, dtype=float)), 0.0, None))
    return np.abs(e) <= 3.0 * sd


def _shares(inside: list[np.ndarray | None]) -> tuple[float, float, float, float, float] | None:
    """The share of the steps with a covariance at which each coordinate was within 3 sigma."""
    steps = [i for i in inside if i is not None]
    if not steps:
        return None
    m = np.mean(steps, axis=0)
    return (float(m[0]), float(m[1]), float(m[2]), float(m[3]), float(m[4]))


def run(controller: Controller, task: Task, plant: Plant,
        max_time_s: float = DEFAULT_MAX_TIME_S, watchdog: WatchdogOptions | None = None,
        max_wall_s: float | None = None, estimator: Estimator | None = None,
        realtime: bool = False, clock: Callable[[], float] = time.perf_counter) -> RunResult:
    """Run one task in closed loop until it succeeds, fails or time runs out.

    The controller acts on the estimator's output (``estimator``; by default
    :func:`~twosr_mpc.estimators.default_estimator` for the controller's robot and the plant's
    sensors); the watchdog reads the estimated configuration (what the robot knows) and the
    success check and the record the plant's truth (its configuration and
    :attr:`~twosr_mpc.loop.interfaces.Plant.stiffness`).

    Statuses: ``"reached"`` (success), ``"max_time"``, a fault the plant detected
    (``"thermistor_fault"``, ``"heater_fault"``, ``"transition_timeout"``), ``"stalled"`` (the
    progress watchdog of :mod:`twosr_mpc.loop.watchdog`: the wheels were told to turn for
    ``watchdog.window_s`` seconds and the measured error did not drop; or the controller says
    so), ``"wall_time"`` (the run took more than ``max_wall_s`` seconds of wall time, when
    given) or the controller's own (``"iteration_cap"``, ...). The trajectory up to the end is
    always kept. ``max_time_s`` must be > 0 and at most :data:`MAX_TIME_S`.

    With ``realtime`` the controller's compute is charged in simulated time, as on the robot,
    where the controller runs beside the plant and not between its steps. A controller step
    started at control tick k (from the estimate of tick k) that took c seconds of wall time
    (``clock``, the process's performance counter by default) reaches the plant at the first
    tick after ``t_k + c``: tick ``k + max(1, ceil(c / dt))``, where the controller starts its
    next step from that tick's estimate. So every command is one tick late at best. A tick at
    which no fresh command arrived (after the first) is a *deadline miss*: the last command
    holds, or the fallback it declared (:attr:`Command.fallback
    <twosr_mpc.loop.interfaces.Command.fallback>`). A controller's status ends the task when
    its command arrives. The result counts the misses and their longest run in a row
    (:class:`~twosr_mpc.loop.result.ComputeStats`).

    The compute of a step is the estimator's update that made its estimate and the
    controller's step, both timed by ``clock`` (the resets are the task's set-up, not
    charged). A controller with a ``bind(timing)`` method is given a
    :class:`~twosr_mpc.loop.interfaces.Timing` before the task: the delay of its
    commands (one control period with ``realtime``, else 0) and the worker its long
    computations run on (:mod:`twosr_mpc.loop.worker`: a
    :class:`~twosr_mpc.loop.worker.SimulatedWorker` with ``realtime``, whose jobs' time is not
    the step's, else an :class:`~twosr_mpc.loop.worker.InlineWorker`, whose jobs are part of
    the step that submits them). The age of the plan a command was sampled from, when the
    controller reports it (``Command.info["plan_age_s"]``), and the worker's jobs are summarised
    in the result's compute.
    """
    require_number(max_time_s, "max_time", maximum=MAX_TIME_S)
    if max_wall_s is not None:
        require_number(max_wall_s, "max_wall")
    wall_start = time.perf_counter()
    dog = ProgressWatchdog(watchdog)
    robot = plant.robot
    tol = task.tol(robot)
    target = task.target_q
    worker: Worker = SimulatedWorker(plant.dt_s, clock) if realtime else InlineWorker(clock)
    bind = getattr(controller, "bind", None)
    if callable(bind):
        bind(Timing(command_delay_s=plant.dt_s if realtime else 0.0, worker=worker))
    controller.reset(task)
    y = plant.reset(task.start_q)
    if estimator is None:
        estimator = default_estimator(controller.robot, y)
    x = estimator.reset(task, y)  # set-up, as the controller's reset: not charged
    estimate_s = 0.0  # the estimator's share of the next step's compute
    truth = plant.stiffness  # the plant's, for the success check and the record only
    ts, qs, stiff = [y.t_s], [plant.q.copy()], [truth]
    est_errors = [_estimation_error(x.q, plant.q)]
    inside = [_within_3_sigma(x, plant.q)]
    tele = {k: [v] for k, v in plant.telemetry().items()}
    vs: list[np.ndarray] = []
    omegas: list[np.ndarray] = []
    compute: list[float] = []
    plan_ages: list[float] = []
    planner_status: dict[str, int] = {}
    saturated = 0
    status = "max_time"
    max_steps = int(math.ceil(max_time_s / plant.dt_s - 1e-9))
    # realtime: the command the plant holds (rest until the first arrives), the one being
    # computed with the tick it arrives at, and the misses
    held = Command((0, 0), np.zeros(5))
    pending: tuple[Command, int] | None = None
    misses = miss_run = miss_run_max = 0

    def controller_step() -> Command:
        """The controller's command from the estimate now, the step's compute recorded (the
        estimator's update and the controller's step, less the worker's jobs)."""
        busy, t0 = worker.busy_s, clock()
        command = controller.make_step(x)
        compute.append(estimate_s + (clock() - t0) - (worker.busy_s - busy))
        used = command.info.get("planner_status")
        if used is not None:
            planner_status[used] = planner_status.get(used, 0) + 1
        age = command.info.get("plan_age_s")
        if age is not None and math.isfinite(age):
            plan_ages.append(float(age))
        return command
    for step in range(max_steps + 1):
        if y.fault is not None:
            status = y.fault
            break
        if truth == ("rigid", "rigid") and task_error(plant.q, target).within(tol):
            status = "reached"
            break
        if step == max_steps:
            break
        if max_wall_s is not None and time.perf_counter() - wall_start > max_wall_s:
            status = "wall_time"
            break
        if realtime:
            fresh = pending is not None and pending[1] <= step
            if pending is not None and fresh:
                held, pending = pending[0], None
            if pending is None:
                computed = controller_step()
                pending = (computed, step + max(1, math.ceil(compute[-1] / plant.dt_s - 1e-9)))
            if step > 0 and not fresh:
                misses += 1
                miss_run += 1
                miss_run_max = max(miss_run_max, miss_run)
            else:
                miss_run = 0
            u = held if fresh or held.fallback is None else held.fallback
        else:
            u = controller_step()
        if u.status is not None:
            status = u.status
            break
        moving = _commanded_peak(controller.robot, x, u.v) > (
            dog.options.moving_fraction * controller.robot.motors.max_wheel_speed_rad_s)
        y = plant.make_step(u)
        t0 = clock()
        x = estimator.make_step(u, y)
        estimate_s = clock() - t0
        goal, phase = _motion_goal(u, x.q, target)
        stalled = dog.update(plant.dt_s, _weighted_error(robot, x.q, goal), moving, phase)
        saturated += int(plant.saturated)
        vs.append(plant.last_v)
        omegas.append(plant.last_omega)
        ts.append(y.t_s)
        qs.append(plant.q.copy())
        est_errors.append(_estimation_error(x.q, plant.q))
        inside.append(_within_3_sigma(x, plant.q))
        truth = plant.stiffness
        stiff.append(truth)
        for k, v in plant.telemetry().items():
            tele[k].append(v)
        if stalled:
            status = "stalled"
            break
    vs.append(np.zeros(5))
    omegas.append(np.zeros(4))
    skid = np.asarray(plant.skid_m, dtype=float)
    success = status == "reached"
    return RunResult(
        task=task,
        planner=controller.name,
        model=plant.model,
        plant=plant.name,
        robot_name=robot.name,
        status=status,
        success=success,
        task_time_s=float(ts[-1]) if success else math.nan,
        t=np.asarray(ts),
        q=np.asarray(qs),
        stiffness=list(stiff),
        v=np.asarray(vs),
        wheel_speed_rad_s=np.asarray(omegas),
        compute_s=np.asarray(compute),
        telemetry={k: np.asarray(v) for k, v in tele.items()},
        saturated_steps=saturated,
        heater_energy_j=float(plant.heater_energy_j),
        heater_switches=(int(plant.heater_switches[0]), int(plant.heater_switches[1])),
        skid_m=(float(skid[0]), float(skid[1]), float(skid[2]), float(skid[3])),
        true_robot=variation_values(robot, controller.robot),
        planner_status=planner_status,
        final_error=task_error(qs[-1], target),
        sensors=str(getattr(getattr(plant, "options", None), "sensors", "ideal")),
        estimated_final_error=task_error(x.q, target),
        estimation=_estimation_summary(est_errors),
        estimate_within_3_sigma=_shares(inside),
        realtime=bool(realtime),
        deadline_misses=misses,
        deadline_miss_run_max=miss_run_max,
        plan_age_s=np.asarray(plan_ages),
        lanes=lane_summary(worker.records) if isinstance(worker, SimulatedWorker) else {},
    )
