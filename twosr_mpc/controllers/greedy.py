"""The paper's greedy motion planner (Algorithm 1), made well-posed, as the baseline.

Each control step, for each of the four stiffness modes: ``v = (W J)^+ W lambda e`` (a weighted
least-squares step towards the target, e = q_t - q), scaled down uniformly so that no wheel
exceeds its speed limit; the one-step prediction ``q* = q + J v dt``; its weighted error
``|W (q_t - q*)|``. The mode with the smallest predicted error wins, except that the previous mode
is kept while it still makes progress (the paper's rule against frequent stiffness changes).

Against the authors' code this version uses a fixed gain (theirs grows with time), the weighted
error norm W = diag(1 / tolerances) (theirs adds metres, radians and 1/m raw), stops on the
tolerances (theirs waits for an error of exactly 0), caps its iterations and respects the
curvature limits of each mode. It plans one step at a time and knows nothing of the thermal
delays: when it wants another mode it requests it (the plant sets the heaters) and waits, with
the wheels still, until the stiffness controller reports the transition finished, as the paper's
main controller does; then it goes on. Within tolerance it requests the rigid mode and waits for
the shape to lock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twosr_mpc.config.params import CONTROL_PERIOD_S, Robot
from twosr_mpc.config.tasks import Task, error_vector, task_error
from twosr_mpc.errors import InputError, require_number
from twosr_mpc.loop.interfaces import Command, Measurement
from twosr_mpc.model.kinematics import get_kinematics
from twosr_mpc.model.modes import MODES, RIGID, curvature_limit, input_columns
from twosr_mpc.model.wheels import wheel_functions, wheel_limit_factor

__all__ = ["GreedyOptions", "GreedyPlanner"]


@dataclass(frozen=True)
class GreedyOptions:
    """Tuning of the greedy planner.

    The defaults are the best found by ``benchmarks/tune_greedy.py`` for the greedy's own mean
    task time through the thermal plant (gain 32 1/s, progress 0.05 1/s: 310.9 s mean over the
    paper's tasks and six random ones drawn like the uniform suite, against 319.0 s for the
    previous defaults, gain 16 and progress 0.1, and 395.5 s for gain 4, progress 0.1), so that
    the MPC is compared with the best greedy, not a straw man.

    Attributes
    ----------
    gain_per_s : float
        The fixed feedback gain lambda (1/s).
    step_s : float or None
        Prediction step dt of Algorithm 1 (s); ``None``: the control period the planner
        receives (:class:`GreedyPlanner`'s ``dt_s``), at which the closed loop calls it.
    min_progress_per_s : float
        The previous mode is kept while it reduces the weighted error at a relative rate of at
        least this (1/s); below it the planner may switch.
    max_iterations : int
        Planner calls after which it gives up with status ``"iteration_cap"``.
    """

    gain_per_s: float = 32.0
    step_s: float | None = None
    min_progress_per_s: float = 0.05
    max_iterations: int = 50_000

    def __post_init__(self) -> None:
        for name in ("gain_per_s", "min_progress_per_s"):
            require_number(getattr(self, name), f"greedy option {name}")
        if self.step_s is not None:
            require_number(self.step_s, "greedy option step_s")
        if self.max_iterations < 1:
            raise InputError("greedy option max_iterations must be >= 1")


class GreedyPlanner:
    """Algorithm 1 of the paper as a closed-loop controller.

    Parameters
    ----------
    robot : Robot
    model : {"exact", "paper"}
        The kinematic model the planner predicts with.
    options : GreedyOptions, optional
    dt_s : float, optional
        The control period (s), received from the plant: Algorithm 1's prediction step unless
        ``options.step_s`` says otherwise.
    """

    name = "greedy"

    def __init__(self, robot: Robot, model: str = "exact",
                 options: GreedyOptions | None = None, dt_s: float = CONTROL_PERIOD_S) -> None:
        self.robot = robot
        self.model = model
        self.options = options or GreedyOptions()
        self.dt_s = require_number(dt_s, "control period dt_s")
        self.step_s = self.dt_s if self.options.step_s is None else float(self.options.step_s)
        self._kin = get_kinematics(robot, model)
        self._V = wheel_functions(robot)
        self._w = np.asarray(robot.weights)
        self._task: Task | None = None
        self._mode: tuple[int, int] = RIGID
        self._pending: tuple[int, int] | None = None
        self._iterations = 0

    def reset(self, task: Task) -> None:
        """Prepare for a new task: rigid mode, no transition pending, the iteration count at 0.

        Parameters
        ----------
        task : Task
            The pose-shape task to plan for.
        """
        self._task = task
        self._mode = RIGID
        self._pending = None
        self._iterations = 0

    def _error(self, q: np.ndarray) -> np.ndarray:
        assert self._task is not None
        return error_vector(q, self._task.target_q)

    def candidate(self, q: np.ndarray, mode: tuple[int, int]) -> tuple[np.ndarray, float]:
        """The step Algorithm 1 proposes in one mode: (v, predicted weighted error).

        The predicted error is ``inf`` when the step would cross the mode's curvature limit.
        """
        opt = self.options
        e = self._error(q)
        jac = np.asarray(self._kin.J(q, mode))
        cols = input_columns(mode)
        wj = self._w[:, None] * jac[:, cols]
        sol, *_ = np.linalg.lstsq(wj, self._w * opt.gain_per_s * e, rcond=None)
        v = np.zeros(5)
        v[list(cols)] = sol
        omega = np.asarray(self._V(q, mode)) @ v
        scale = wheel_limit_factor(omega, self.robot.motors.max_wheel_speed_rad_s)
        if scale < 1.0:
            v *= scale
        q_next = q + jac @ v * self.step_s
        limit_k = curvature_limit(mode, self.robot.geometry)
        if mode != RIGID and np.any(np.abs(q_next[3:]) > limit_k):
            return v, math.inf
        return v, float(np.linalg.norm(self._w * self._error(q_next)))

    def make_step(self, y: Measurement) -> Command:
        """One iteration of Algorithm 1 from the latest measurement.

        Within the task's tolerances: the rigid mode with the wheels still (phase ``"lock"``).
        While a requested stiffness change is under way: that mode with the wheels still (phase
        ``"wait"``). Otherwise the best mode's step; the status ``"stalled"`` when no mode
        lowers the weighted error, ``"iteration_cap"`` after ``options.max_iterations``.

        Parameters
        ----------
        y : Measurement
            The latest reading (time, configuration, stiffness of each segment).

        Returns
        -------
        Command
            Requested stiffness and input ``[v1, v2, u0, v0, r0]``.
        """
        if self._task is None:
            raise RuntimeError("GreedyPlanner.make_step called before reset(task)")
        q = np.asarray(y.q, dtype=float)
        tol = self._task.tol(self.robot)
        if task_error(q, self._task.target_q).within(tol):
            self._mode, self._pending = RIGID, None
            return Command(RIGID, np.zeros(5), info={"phase": "lock"})
        if self._pending is not None:
            if y.mode != self._pending:
                return Command(self._pending, np.zeros(5), info={"phase": "wait"})
            self._pending = None
        self._iterations += 1
        if self._iterations > self.options.max_iterations:
            return Command(RIGID, np.zeros(5), status="iteration_cap")
        current = y.mode if y.mode is not None else self._mode
        err_now = float(np.linalg.norm(self._w * self._error(q)))
        proposals = {mode: self.candidate(q, mode) for mode in MODES}
        best = min(MODES, key=lambda m: proposals[m][1])
        if best != current:
            prev_rate = (err_now - proposals[current][1]) / (self.step_s * err_now)
            if prev_rate >= self.options.min_progress_per_s:
                best = current
        if not proposals[best][1] < err_now:
            return Command(RIGID, np.zeros(5), status="stalled")
        self._mode = best
        if best != current:
            self._pending = best
            return Command(best, np.zeros(5), info={"phase": "wait"})
        return Command(best, proposals[best][0], info={"predicted_error": proposals[best][1]})
