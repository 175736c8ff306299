"""Pose-shape tasks (start -> target configuration) and the task error metric.

A :class:`Task` holds a start and a target configuration and, optionally, its own tolerances;
:func:`task_error` measures a configuration against a target per coordinate kind (position,
heading wrapped to (-pi, pi], curvature), :func:`error_vector` is the same error as one vector.
Suite files (one ``[[task]]`` table per task) are read by :mod:`twosr_mpc.config.suites`,
random tasks drawn by :mod:`twosr_mpc.config.random_tasks`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from twosr_mpc.config.params import Robot, Tolerances
from twosr_mpc.errors import InputError
from twosr_mpc.model.collision import self_collision
from twosr_mpc.model.modes import as_q

__all__ = ["Task", "TaskError", "task_error", "error_vector", "wrap_angle", "task_configuration",
           "MAX_POSITION_M", "MAX_HEADING_RAD"]


#: Largest |x|, |y| of a task's configuration (m): the paper's workspace is 0.3 m across; far
#: beyond this the planners' weighted error (1 / position tolerance) overflows.
MAX_POSITION_M = 1.0e3
#: Largest |phi| of a task's configuration (rad); headings are compared modulo 2 pi, and beyond
#: this a heading has lost the precision that its tolerance needs.
MAX_HEADING_RAD = 1.0e3


def task_configuration(q: object, robot: Robot, what: str = "q") -> np.ndarray:
    """Validate a start or target configuration: 5 finite numbers, curvatures within 2 pi / l,
    |x|, |y| <= :data:`MAX_POSITION_M` and |phi| <= :data:`MAX_HEADING_RAD`, and no two parts
    of the body through each other (:func:`~twosr_mpc.model.collision.self_collision`: the LU
    blocks, a block and the other half's segment or links, the two segments)."""
    arr = as_q(q, robot.geometry, what)
    for i, name, limit, unit in ((0, "x", MAX_POSITION_M, "m"), (1, "y", MAX_POSITION_M, "m"),
                                 (2, "phi", MAX_HEADING_RAD, "rad")):
        if abs(arr[i]) > limit:
            raise InputError(f"{what}: {name} = {arr[i]:g} {unit} is beyond its limit "
                             f"|{name}| <= {limit:g} {unit}")
    hit = self_collision(arr, robot)
    if hit == "lu1/lu2":
        raise InputError(f"{what}: curvatures ({arr[3]:g}, {arr[4]:g}) 1/m make the two LUs "
                         "overlap")
    if hit is not None:
        a, b = hit.split("/")
        raise InputError(f"{what}: curvatures ({arr[3]:g}, {arr[4]:g}) 1/m make {a} and {b} "
                         "pass through each other")
    return arr


def wrap_angle(a: float | np.ndarray) -> Any:
    """Wrap an angle (or array of angles) into [-pi, pi)."""
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


def error_vector(q: np.ndarray, target: np.ndarray) -> np.ndarray:
    """``target - q`` with the heading difference wrapped into [-pi, pi): the error every
    planner steers by (weighted by ``robot.weights``)."""
    e = np.asarray(target, dtype=float) - np.asarray(q, dtype=float)
    e[2] = float(wrap_angle(e[2]))
    return e


@dataclass(frozen=True)
class TaskError:
    """How far a configuration is from a target, per kind of coordinate."""

    position_m: float
    orientation_rad: float
    curvature_per_m: float

    def within(self, tol: Tolerances) -> bool:
        """Whether every part is within its tolerance."""
        return (
            self.position_m <= tol.position_m
            and self.orientation_rad <= tol.orientation_rad
            and self.curvature_per_m <= tol.curvature_per_m
        )

    def as_dict(self) -> dict[str, float]:
        """The errors by field name (``position_m``, ``orientation_rad``, ``curvature_per_m``)."""
        return dataclasses.asdict(self)


def task_error(q: np.ndarray, target: np.ndarray) -> TaskError:
    """Position error (Euclidean), heading error (wrapped) and the larger curvature error."""
    d = np.asarray(target, dtype=float) - np.asarray(q, dtype=float)
    return TaskError(
        position_m=float(math.hypot(d[0], d[1])),
        orientation_rad=float(abs(wrap_angle(d[2]))),
        curvature_per_m=float(max(abs(d[3]), abs(d[4]))),
    )


@dataclass(frozen=True)
class Task:
    """A pose-shape task: reach ``target`` from ``start`` and end with both segments rigid.

    ``tolerances`` overrides the robot's when given.
    """

    name: str
    start: tuple[float, ...]
    target: tuple[float, ...]
    tolerances: Tolerances | None = None

    @classmethod
    def from_arrays(
        cls, name: str, start: object, target: object, robot: Robot,
        tolerances: Tolerances | None = None,
    ) -> Task:
        """Validate start and target (see :func:`task_configuration`)."""
        s = task_configuration(start, robot, "start")
        t = task_configuration(target, robot, "target")
        return cls(name, tuple(float(x) for x in s), tuple(float(x) for x in t), tolerances)

    def tol(self, robot: Robot) -> Tolerances:
        """The tolerances in force for this task."""
        return self.tolerances if self.tolerances is not None else robot.tolerances

    @property
    def start_q(self) -> np.ndarray:
        """The start configuration as an array, shape (5,)."""
        return np.asarray(self.start, dtype=float)

    @property
    def target_q(self) -> np.ndarray:
        """The target configuration as an array, shape (5,)."""
        return np.asarray(self.target, dtype=float)


