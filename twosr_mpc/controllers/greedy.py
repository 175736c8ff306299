"""The paper's greedy motion planner (Algorithm 1) as the baseline, and a weighted variant.

:class:`GreedyPlanner` (``"greedy"``) is Algorithm 1 as the paper writes it. Each control step,
for each of the four stiffness modes: the step ``v = J^+ lambda e`` (line 6, e = q_t - q, the
pseudo-inverse over the mode's input columns), scaled down uniformly so that no wheel exceeds its
speed limit; the one-step prediction ``q* = q + J v dt`` (lines 7-8); its plain Euclidean distance
``|q_t - q*|`` to the target (line 9). The mode with the smallest distance wins (line 10), except
that the previously chosen mode is kept as long as it still moves the robot (lines 11-13:
``|q - q*[i_prev]| > 0``; in floating point, above :attr:`GreedyOptions.still_distance`). The
first ``i_prev`` is rigid, the mode the robot starts in (the authors' code chooses freely on its
first step, where its growing gain is still near zero; docs/design.md §8.2).

The only departures from the paper are the ones that make it well-posed on a robot: a fixed gain
(the authors' code lets lambda grow with time), the stop on the per-coordinate tolerances with the
rigid lock (the paper loops until the error is exactly 0), an iteration cap and the curvature
limits of each mode (a step that would cross one is not taken), and the status ``"stalled"`` when
the chosen mode no longer moves (the paper's loop would spin for ever). It plans one step at a time
and knows nothing of the thermal delays: when it wants another mode it requests it (the plant sets
the heaters) and waits, with the wheels still, until the stiffness controller reports the
transition finished, as the paper's main controller does; then it goes on. Within tolerance it
requests the rigid mode and waits for the shape to lock.

:class:`WeightedGreedyPlanner` (``"greedy-weighted"``) is the earlier baseline of this project,
kept under its own name: the step ``(W J)^+ W lambda e`` and the mode choice both use the weighted
norm ``|W e|`` with W = diag(1 / tolerances), and the previous mode is kept while its weighted
error falls at a relative rate of at least ``min_progress_per_s``. It is faster than Algorithm 1
on some tasks and slower on others; the bench runs both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twosr_mpc.config.params import CONTROL_PERIOD_S, Robot
from twosr_mpc.config.tasks import Task, error_vector, task_error
from twosr_mpc.controllers.confidence import (
    DECISION_Z,
    confidently_within,
    deadband,
    decision_sigma,
    q_sigma,
)
from twosr_mpc.errors import InputError, require_number
from twosr_mpc.loop.interfaces import Command, Estimate
from twosr_mpc.model.kinematics import get_kinematics
from twosr_mpc.model.modes import MODES, RIGID, curvature_limit, input_columns
from twosr_mpc.model.wheels import wheel_functions, wheel_limit_factor

__all__ = ["GreedyOptions", "GreedyPlanner", "Proposal", "WeightedGreedyOptions",
           "WeightedGreedyPlanner"]

Mode = tuple[int, int]


@dataclass(frozen=True)
class GreedyOptions:
    """Tuning of Algorithm 1 (:class:`GreedyPlanner`).

    The default gain is the best found by ``benchmarks/tune_greedy.py --planner greedy`` for the
    planner's own mean task time through the thermal plant (see ``docs/benchmarks.md``).

    Attributes
    ----------
    gain_per_s : float
        The fixed feedback gain lambda (1/s).
    step_s : float or None
        Prediction step dt of Algorithm 1 (s); ``None``: the control period the planner
        receives (:class:`GreedyPlanner`'s ``dt_s``), at which the closed loop calls it.
    still_distance : float
        A mode whose predicted step ``|q - q*|`` (the paper's plain distance, metres, radians and
        1/m together) is at most this counts as not moving (line 12's ``> 0`` in floating
        point): it is no longer kept, and a chosen mode that does not move ends the task as
        ``"stalled"``.
    max_iterations : int
        Planner calls after which it gives up with status ``"iteration_cap"``.
    """

    gain_per_s: float = 32.0
    step_s: float | None = None
    still_distance: float = 1e-12
    max_iterations: int = 50_000

    def __post_init__(self) -> None:
        for name in ("gain_per_s", "still_distance"):
            require_number(getattr(self, name), f"greedy option {name}")
        _check_common(self.step_s, self.max_iterations)


@dataclass(frozen=True)
class WeightedGreedyOptions:
    """Tuning of the weighted variant (:class:`WeightedGreedyPlanner`).

    The defaults are the best found by ``benchmarks/tune_greedy.py --planner greedy-weighted``
    for the variant's own mean task time through the thermal plant (gain 32 1/s, progress
    0.05 1/s: see ``docs/benchmarks.md``).

    Attributes
    ----------
    gain_per_s : float
        The fixed feedback gain lambda (1/s).
    step_s : float or None
        Prediction step (s); ``None``: the control period the planner receives.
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
        _check_common(self.step_s, self.max_iterations)


def _check_common(step_s: float | None, max_iterations: int) -> None:
    if step_s is not None:
        require_number(step_s, "greedy option step_s")
    if max_iterations < 1:
        raise InputError("greedy option max_iterations must be >= 1")


@dataclass(frozen=True)
class Proposal:
    """The step a greedy planner proposes in one mode.

    Attributes
    ----------
    v : numpy.ndarray, shape (5,)
        The input ``[v1, v2, u0, v0, r0]``, scaled to the wheels' limit.
    q_next : numpy.ndarray, shape (5,)
        The one-step prediction ``q + J v dt``.
    feasible : bool
        False when the prediction crosses the mode's curvature limit (the step is not taken).
    """

    v: np.ndarray
    q_next: np.ndarray
    feasible: bool


class _Greedy:
    """What both greedy planners share: the proposal per mode, the tolerance stop and rigid
    lock, waiting out a stiffness change, the iteration cap. Subclasses choose the mode."""

    name = "greedy"
    options: GreedyOptions | WeightedGreedyOptions

    def __init__(self, robot: Robot, model: str, options: GreedyOptions | WeightedGreedyOptions,
                 dt_s: float) -> None:
        self.robot = robot
        self.model = model
        self.options = options
        self.dt_s = require_number(dt_s, "control period dt_s")
        self.step_s = self.dt_s if options.step_s is None else float(options.step_s)
        self._kin = get_kinematics(robot, model)
        self._V = wheel_functions(robot)
        self._w = np.asarray(robot.weights)
        self._task: Task | None = None
        self._mode: Mode = RIGID
        self._pending: Mode | None = None
        self._iterations = 0
        self._sigma = np.zeros(5)  # the estimate's standard deviations (zero: exact)
        self._cov: np.ndarray | None = None  # and its covariance (None: exact)
        self._band = np.zeros(5)  # the dead-band's sigmas (decision_sigma)
        self._stiffness: tuple[str, str] = ("rigid", "rigid")  # as the estimate calls them

    def reset(self, task: Task) -> None:
        """Prepare for a new task: the robot rigid, no transition pending, the iteration count
        at 0.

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
        """The error it steers by. On an estimate: within the estimate's noise, zero
        (:func:`deadband`); and the curvature of a segment that is not soft, zero while it is
        confidently within its tolerance (:data:`DECISION_Z` sigma to spare). Algorithm 1's
        bends leave no error with the exact configuration, so it never melts a segment again
        for one within tolerance; on an estimate each bend leaves up to the noise, and chasing
        that cost greedy a second heating cycle on paper-5 (357.6 s against 291.3 s)."""
        if self._task is None:
            raise RuntimeError(f"{type(self).__name__} used before reset(task)")
        e = error_vector(q, self._task.target_q)
        if not np.any(self._band):
            return e
        e = deadband(e, self._band)
        tol = self._task.tol(self.robot).curvature_per_m
        for j in (0, 1):
            settled = abs(e[3 + j]) + DECISION_Z * self._sigma[3 + j] <= tol
            if self._stiffness[j] != "soft" and settled:
                e[3 + j] = 0.0
        return e

    def propose(self, q: np.ndarray, mode: Mode, weights: np.ndarray | None = None) -> Proposal:
        """The step proposed in one mode: ``(W J)^+ W lambda e`` over the mode's input columns
        (W the identity when ``weights`` is None: Algorithm 1's ``J^+ lambda e``), scaled
        uniformly so that no wheel exceeds its limit, and its one-step prediction.

        Parameters
        ----------
        q : array_like, shape (5,)
            The configuration now.
        mode : tuple of int
            The stiffness mode.
        weights : array_like, shape (5,), optional
            Row weights of the least-squares step.

        Returns
        -------
        Proposal
        """
        q = np.asarray(q, dtype=float)
        w = np.ones(5) if weights is None else np.asarray(weights, dtype=float)
        e = self._error(q)
        jac = np.asarray(self._kin.J(q, mode))
        cols = input_columns(mode)
        sol, *_ = np.linalg.lstsq(w[:, None] * jac[:, cols], w * self.options.gain_per_s * e,
                                  rcond=None)
        v = np.zeros(5)
        v[list(cols)] = sol
        omega = np.asarray(self._V(q, mode)) @ v
        scale = wheel_limit_factor(omega, self.robot.motors.max_wheel_speed_rad_s)
        if scale < 1.0:
            v *= scale
        q_next = q + jac @ v * self.step_s
        limit_k = curvature_limit(mode, self.robot.geometry)
        feasible = mode == RIGID or not np.any(np.abs(q_next[3:]) > limit_k)
        return Proposal(v, q_next, bool(feasible))

    def _choose(self, q: np.ndarray, current: Mode) -> tuple[Mode, Proposal] | None:
        """The mode to move in now and its proposal, or None when stalled. ``current`` is the
        measured mode (the last chosen one while a segment is transitioning); ``self._mode``
        the last chosen mode (rigid at the start and after the lock)."""
        raise NotImplementedError

    def make_step(self, y: Estimate) -> Command:
        """One iteration of the planner from the latest measurement.

        Within the task's tolerances: the rigid mode with the wheels still (phase ``"lock"``).
        While a requested stiffness change is under way: that mode with the wheels still (phase
        ``"wait"``). Otherwise the chosen mode's step; the status ``"stalled"`` when the planner
        has nowhere to go, ``"iteration_cap"`` after ``options.max_iterations``.

        Parameters
        ----------
        y : Estimate
            The latest reading (time, configuration, stiffness of each segment).

        Returns
        -------
        Command
            Requested stiffness and input ``[v1, v2, u0, v0, r0]``.
        """
        if self._task is None:
            raise RuntimeError(f"{type(self).__name__}.make_step called before reset(task)")
        q = np.asarray(y.q, dtype=float)
        self._sigma = q_sigma(y.q_covariance)
        self._cov = None if y.q_covariance is None else np.asarray(y.q_covariance, dtype=float)
        self._band = decision_sigma(y.q_covariance, y.soft_curvature_sigma)
        self._stiffness = y.stiffness
        if confidently_within(q, self._task.target_q, self._sigma, self._task.tol(self.robot)):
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
        choice = self._choose(q, current)
        if choice is None:
            if np.any(self._sigma) and task_error(q, self._task.target_q).within(
                    self._task.tol(self.robot)):
                # every error is within the estimate's noise but not yet with confidence
                # within tolerance (a soft curvature walks): lock, and let the frames decide
                # once the shape is rigid
                self._mode, self._pending = RIGID, None
                return Command(RIGID, np.zeros(5), info={"phase": "lock"})
            return Command(RIGID, np.zeros(5), status="stalled")
        best, proposal = choice
        self._mode = best
        if best != current:
            self._pending = best
            return Command(best, np.zeros(5), info={"phase": "wait"})
        return Command(best, proposal.v)


class GreedyPlanner(_Greedy):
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
    options: GreedyOptions

    def __init__(self, robot: Robot, model: str = "exact",
                 options: GreedyOptions | None = None, dt_s: float = CONTROL_PERIOD_S) -> None:
        super().__init__(robot, model, options or GreedyOptions(), dt_s)

    def distance(self, q: np.ndarray) -> float:
        """The paper's plain Euclidean distance ``|q_t - q|`` (heading difference wrapped)."""
        return float(np.linalg.norm(self._error(np.asarray(q, dtype=float))))

    def moves(self, q: np.ndarray, proposal: Proposal) -> bool:
        """Line 12: whether the mode still moves the robot, ``|q - q*| > still_distance``. On an
        estimate it must also move it towards the target by more than the estimate can tell:
        the step's predicted decrease of the distance, ``e . dq / |e|``, above ``DECISION_Z``
        of its own standard deviation, ``sqrt(dq' P dq) / |e|`` (a step across the error, such
        as a Case-3 bend against curvature errors of opposite signs, is still)."""
        q = np.asarray(q, dtype=float)
        dq = proposal.q_next - q
        if not (proposal.feasible and float(np.linalg.norm(dq)) > self.options.still_distance):
            return False
        if self._cov is None:
            return True
        e = self._error(q)
        norm = float(np.linalg.norm(e))
        if norm == 0.0:
            return False
        return float(e @ dq) > DECISION_Z * math.sqrt(max(float(dq @ self._cov @ dq), 0.0))

    def _choose(self, q: np.ndarray, current: Mode) -> tuple[Mode, Proposal] | None:
        proposals = {mode: self.propose(q, mode) for mode in MODES}
        dist = {m: self.distance(p.q_next) if p.feasible else math.inf
                for m, p in proposals.items()}
        best = min(MODES, key=lambda m: dist[m])         # line 10 (first of equals, as argmin)
        prev = self._mode                                # i_prev: rigid at the start, as the robot
        if best != prev and self.moves(q, proposals[prev]):
            best = prev                                  # lines 11-13
        if not self.moves(q, proposals[best]):
            return None
        return best, proposals[best]


class WeightedGreedyPlanner(_Greedy):
    """The weighted variant of Algorithm 1 (the project's earlier baseline).

    Parameters
    ----------
    robot : Robot
    model : {"exact", "paper"}
        The kinematic model the planner predicts with.
    options : WeightedGreedyOptions, optional
    dt_s : float, optional
        The control period (s), received from the plant.
    """

    name = "greedy-weighted"
    options: WeightedGreedyOptions

    def __init__(self, robot: Robot, model: str = "exact",
                 options: WeightedGreedyOptions | None = None,
                 dt_s: float = CONTROL_PERIOD_S) -> None:
        super().__init__(robot, model, options or WeightedGreedyOptions(), dt_s)

    def candidate(self, q: np.ndarray, mode: Mode) -> tuple[np.ndarray, float]:
        """The step proposed in one mode and its predicted weighted error ``|W (q_t - q*)|``
        (``inf`` when the step would cross the mode's curvature limit)."""
        p = self.propose(q, mode, self._w)
        if not p.feasible:
            return p.v, math.inf
        return p.v, self.weighted_error(p.q_next)

    def weighted_error(self, q: np.ndarray) -> float:
        """``|W (q_t - q)|``, W = diag(1 / tolerances)."""
        return float(np.linalg.norm(self._w * self._error(np.asarray(q, dtype=float))))

    def _choose(self, q: np.ndarray, current: Mode) -> tuple[Mode, Proposal] | None:
        err_now = self.weighted_error(q)
        proposals = {mode: self.propose(q, mode, self._w) for mode in MODES}
        err = {m: self.weighted_error(p.q_next) if p.feasible else math.inf
               for m, p in proposals.items()}
        best = min(MODES, key=lambda m: err[m])
        if best != current:
            prev_rate = (err_now - err[current]) / (self.step_s * err_now)
            if prev_rate >= self.options.min_progress_per_s:
                best = current
        if not err[best] < err_now:
            return None
        return best, proposals[best]
