"""The closed loop: the only place where time advances.

::

    y = plant.reset(task.start_q)
    while not done:
        u = controller.make_step(y)
        y = plant.make_step(u)

A task succeeds when the true configuration is within tolerance and both segments are rigid
(the shape locked). The plants are in :mod:`twosr_mpc.plant`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .errors import InputError, require_number
from .params import Robot
from .planners.base import Command, Controller, Measurement
from .plant import IdealPlant, Plant, PlantOptions, motion_mode
from .tasks import Task, TaskError, error_vector, task_error
from .watchdog import ProgressWatchdog, WatchdogOptions
from .wheels import wheel_functions

__all__ = ["PlantLike", "RunResult", "run", "solve", "PLANTS", "MAX_TIME_S"]

PLANTS = ("thermal", "ideal")

#: Longest simulated time of one task (s): a day, 4.3 million control periods of the default
#: plant, where the shipped tasks take minutes; beyond it a time limit is a typo.
MAX_TIME_S = 86400.0


class PlantLike(Protocol):
    """What :func:`run` needs of a plant."""

    robot: Robot
    model: str
    dt_s: float
    last_v: np.ndarray
    last_omega: np.ndarray
    saturated: bool

    @property
    def heater_energy_j(self) -> float: ...

    def reset(self, q0: np.ndarray) -> Measurement: ...

    def make_step(self, u: Command) -> Measurement: ...

    def telemetry(self) -> dict[str, np.ndarray]: ...


@dataclass
class RunResult:
    """Everything one closed-loop task produced.

    Arrays are sampled at the control period; sample k holds the state at ``t[k]`` and the input
    applied from ``t[k]`` to ``t[k+1]`` (zero on the last sample). ``sigma[k]`` is 1 for a segment
    that is not rigid (soft or transitioning) and ``stiffness[k]`` names the state.
    """

    task: Task
    planner: str
    model: str
    plant: str
    robot_name: str
    status: str
    success: bool
    task_time_s: float
    t: np.ndarray
    q: np.ndarray
    stiffness: list[tuple[str, str]]
    v: np.ndarray
    wheel_speed_rad_s: np.ndarray
    compute_s: np.ndarray
    telemetry: dict[str, np.ndarray] = field(default_factory=dict)
    saturated_steps: int = 0
    heater_energy_j: float = 0.0
    planner_status: dict[str, int] = field(default_factory=dict)
    final_error: TaskError = field(default_factory=lambda: TaskError(math.nan, math.nan, math.nan))

    @property
    def sigma(self) -> np.ndarray:
        """(n, 2) ints: 1 where a segment is not rigid."""
        return np.array([[int(s != "rigid") for s in pair] for pair in self.stiffness],
                        dtype=int).reshape(-1, 2)

    @property
    def mode_sequence(self) -> list[list[int]]:
        """The stiffness phases in order (1 = not rigid), consecutive repeats merged."""
        phases: list[list[int]] = []
        for s in self.sigma.tolist():
            if not phases or phases[-1] != s:
                phases.append([int(s[0]), int(s[1])])
        return phases

    @property
    def stiffness_switches(self) -> int:
        """How many times a segment left or regained the rigid state."""
        sig = self.sigma
        return int(np.sum(np.abs(np.diff(sig, axis=0)))) if len(sig) > 1 else 0

    def to_dict(self) -> dict:
        """A JSON-ready dict (the ``solve --json`` output)."""
        c = self.compute_s

        def pct(p: float) -> float:
            return float(np.percentile(c, p)) if c.size else 0.0

        traj = {
            "t": self.t.tolist(),
            "q": self.q.tolist(),
            "sigma": self.sigma.tolist(),
            "stiffness": [list(s) for s in self.stiffness],
            "v": self.v.tolist(),
            "wheel_speed_rad_s": self.wheel_speed_rad_s.tolist(),
        }
        traj.update({k: v.tolist() for k, v in self.telemetry.items()})
        return {
            "success": self.success,
            "status": self.status,
            "planner": self.planner,
            "model": self.model,
            "plant": self.plant,
            "robot": self.robot_name,
            "task": {"name": self.task.name, "start": list(self.task.start),
                     "target": list(self.task.target)},
            "task_time_s": self.task_time_s,
            "stiffness_switches": self.stiffness_switches,
            "mode_sequence": self.mode_sequence,
            "final_error": self.final_error.as_dict(),
            "heater_energy_j": self.heater_energy_j,
            "saturated_steps": self.saturated_steps,
            "planner_status": dict(self.planner_status),
            "compute": {
                "total_s": float(np.sum(c)) if c.size else 0.0,
                "steps": int(c.size),
                "per_step_p50_s": pct(50),
                "per_step_p95_s": pct(95),
                "max_s": float(np.max(c)) if c.size else 0.0,
            },
            "trajectory": traj,
        }


def _commanded_peak(robot: Robot, y: Measurement, v: np.ndarray) -> float:
    """The fastest wheel speed (rad/s) the command asks for in the measured stiffness state."""
    mode, columns = motion_mode(y.stiffness)
    if not columns:
        return 0.0
    allowed = np.zeros(5)
    allowed[columns] = np.asarray(v, dtype=float)[columns]
    omega = np.asarray(wheel_functions(robot)(y.q, mode)) @ allowed
    return float(np.max(np.abs(omega))) if np.all(np.isfinite(omega)) else 0.0


def _weighted_error(robot: Robot, q: np.ndarray, target: np.ndarray) -> float:
    return float(np.linalg.norm(np.asarray(robot.weights) * error_vector(q, target)))


def run(controller: Controller, task: Task, plant: PlantLike,
        max_time_s: float = 3600.0, watchdog: WatchdogOptions | None = None,
        max_wall_s: float | None = None) -> RunResult:
    """Run one task in closed loop until it succeeds, fails or time runs out.

    Statuses: ``"reached"`` (success), ``"max_time"``, a fault the plant detected
    (``"thermistor_fault"``, ``"heater_fault"``, ``"transition_timeout"``), ``"stalled"`` (the
    progress watchdog of :mod:`twosr_mpc.watchdog`: the wheels were told to turn for
    ``watchdog.window_s`` seconds and the measured error did not drop; or the controller says
    so), ``"wall_time"`` (the run took more than ``max_wall_s`` seconds of wall time, when
    given) or the controller's own (``"iteration_cap"``, ...). The trajectory up to the end is
    always kept. ``max_time_s`` must be > 0 and at most :data:`MAX_TIME_S`.
    """
    require_number(max_time_s, "max_time", maximum=MAX_TIME_S)
    if max_wall_s is not None:
        require_number(max_wall_s, "max_wall")
    wall_start = time.perf_counter()
    dog = ProgressWatchdog(watchdog)
    robot = plant.robot
    tol = task.tol(robot)
    target = task.target_q
    controller.reset(task)
    y = plant.reset(task.start_q)
    ts, qs, stiff = [y.t_s], [y.q], [y.stiffness]
    tele = {k: [v] for k, v in plant.telemetry().items()}
    vs: list[np.ndarray] = []
    omegas: list[np.ndarray] = []
    compute: list[float] = []
    planner_status: dict[str, int] = {}
    saturated = 0
    status = "max_time"
    max_steps = int(math.ceil(max_time_s / plant.dt_s - 1e-9))
    for step in range(max_steps + 1):
        if y.fault is not None:
            status = y.fault
            break
        if y.rigid and task_error(y.q, target).within(tol):
            status = "reached"
            break
        if step == max_steps:
            break
        if max_wall_s is not None and time.perf_counter() - wall_start > max_wall_s:
            status = "wall_time"
            break
        t0 = time.perf_counter()
        u = controller.make_step(y)
        compute.append(time.perf_counter() - t0)
        used = u.info.get("planner_status")
        if used is not None:
            planner_status[used] = planner_status.get(used, 0) + 1
        if u.status is not None:
            status = u.status
            break
        moving = _commanded_peak(robot, y, u.v) > (
            dog.options.moving_fraction * robot.motors.max_wheel_speed_rad_s)
        y = plant.make_step(u)
        stalled = dog.update(plant.dt_s, _weighted_error(robot, y.q, target), moving)
        saturated += int(plant.saturated)
        vs.append(plant.last_v)
        omegas.append(plant.last_omega)
        ts.append(y.t_s)
        qs.append(y.q)
        stiff.append(y.stiffness)
        for k, v in plant.telemetry().items():
            tele[k].append(v)
        if stalled:
            status = "stalled"
            break
    vs.append(np.zeros(5))
    omegas.append(np.zeros(4))
    success = status == "reached"
    return RunResult(
        task=task,
        planner=controller.name,
        model=plant.model,
        plant="ideal" if isinstance(plant, IdealPlant) else "thermal",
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
        planner_status=planner_status,
        final_error=task_error(qs[-1], target),
    )


def make_plant(robot: Robot, model: str = "exact", plant: str = "thermal",
               options: PlantOptions | None = None) -> PlantLike:
    """A plant by name: ``"thermal"`` (the full plant) or ``"ideal"`` (instant stiffness)."""
    options = options or PlantOptions()
    if plant == "thermal":
        return Plant(robot, model, options)
    if plant == "ideal":
        return IdealPlant(robot, model, options.dt_s)
    raise InputError(f"unknown plant {plant!r}: choose one of {', '.join(PLANTS)}")


def solve(
    task: Task,
    robot: Robot,
    planner: str = "greedy",
    model: str = "exact",
    max_time_s: float = 3600.0,
    plant: str = "thermal",
    plant_options: PlantOptions | None = None,
    max_wall_s: float | None = None,
) -> RunResult:
    """Solve a pose-shape task with a named planner through a named plant (see :func:`run`)."""
    from .planners import make_planner

    controller = make_planner(planner, robot, model)
    return run(controller, task, make_plant(robot, model, plant, plant_options), max_time_s,
               max_wall_s=max_wall_s)
