"""An open-loop thermal estimate: the controller's thermal model driven by its own heater
requests, blind to the thermistors.

This is what the MPC used before it read a sensor: on its own robot it matches the plant to
rounding, on any other robot it drifts without noticing. It stays as the reference of what
feedback and adaptation buy (``docs/robustness.md``).
"""

from __future__ import annotations

import numpy as np

from twosr_mpc.config.params import Robot
from twosr_mpc.config.tasks import Task
from twosr_mpc.loop.interfaces import Command, Estimate, Measurement, exact_q
from twosr_mpc.model.thermal import FibreThermal, request_setpoints

__all__ = ["OpenLoopThermal"]


class OpenLoopThermal:
    """The thermal model stepped with the requested set-points; stiffness from its state.

    Parameters
    ----------
    robot : Robot
        The controller's robot (its model).
    """

    name = "open_loop"

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self._model = FibreThermal(robot)
        self._t_s = 0.0

    def _estimate(self, y: Measurement) -> Estimate:
        m = self._model
        return Estimate(y.t_s, exact_q(y, "open-loop"), m.stiffness, melt_fraction=m.melt_fraction,
                        melt_sigma=np.zeros(2), temperature_c=m.temperature_c,
                        predictor=lambda segment=None: m.copy(), fault=y.fault)

    def reset(self, task: Task, y0: Measurement) -> Estimate:
        """Start a new task: the model at the robot file's ambient temperature."""
        self._model = FibreThermal(self.robot)
        self._t_s = y0.t_s
        return self._estimate(y0)

    def make_step(self, u: Command, y: Measurement) -> Estimate:
        """Step the model over the elapsed time with the set-points ``u`` asked for."""
        if y.t_s > self._t_s:
            self._model.step(request_setpoints(self.robot, u.sigma, u.warm), y.t_s - self._t_s)
            self._t_s = y.t_s
        return self._estimate(y)
