"""One motion step of a plant: stopped on the mode's curvature limit and where the body would
run into itself."""

from __future__ import annotations

import numpy as np

from twosr_mpc.config.params import Robot
from twosr_mpc.errors import require_number
from twosr_mpc.model.collision import self_collision
from twosr_mpc.model.kinematics import Kinematics
from twosr_mpc.model.modes import RIGID, curvature_limit


def check_dt(dt_s: float) -> float:
    return require_number(dt_s, "plant dt")


def collides(robot: Robot, q: np.ndarray, q_next: np.ndarray) -> bool:
    """Whether a step that changes the shape takes the body from free into a self-collision
    (a step that keeps the curvatures cannot; only shape changes are checked)."""
    if np.array_equal(q[3:], q_next[3:]) or not np.all(np.isfinite(q_next)):
        return False
    return self_collision(q_next, robot) is not None and self_collision(q, robot) is None


def move_step(kin: Kinematics, robot: Robot, q: np.ndarray, mode: tuple[int, int],
               v: np.ndarray, dt_s: float) -> np.ndarray:
    """One step of the motion in mode, stopped on the mode's curvature limit.

    A step that would cross the limit is shortened to land on it (pose and curvatures stay
    consistent: nothing is clipped). A shape already beyond the limit (bent in a one-soft mode
    further than both soft allow, pi / l) keeps what it has: it may not grow, nor jump back.
    """
    if mode == RIGID:
        return np.asarray(kin.step(q, mode, v, dt_s)).ravel()
    bound = max(curvature_limit(mode, robot.geometry), float(np.max(np.abs(q[3:]))))
    return kin.step_to_limit(q, mode, v, dt_s, bound)[0]
