"""The MPC's solves as worker jobs, and the plans its control steps sample meanwhile.

The MPC's control step (:meth:`~twosr_mpc.controllers.mpc.planner.MPCPlanner.make_step`) calls no
solver: the mode layer's MILP and the motion NLPs are jobs on the loop's worker
(:mod:`twosr_mpc.loop.worker`; lane ``"modes"`` for the schedule, ``"motion"`` for the drive and
the bends), at most one of each kind in flight (:class:`JobSlot`). Each step samples the latest
motion plan (:class:`HeldMotion`) at the time its command will act, and the latest schedule at
its age. With free compute a job is done when it is submitted, so the step uses its result at
once, exactly as a step that called the solver itself.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from twosr_mpc.controllers.mpc.drive import DrivePlan
from twosr_mpc.controllers.mpc.motion import MotionPlan
from twosr_mpc.loop.worker import Job, Worker

__all__ = ["HeldMotion", "JobSlot", "MODES_LANE", "MOTION_LANE"]

#: The worker lane of the mode layer's schedule solves.
MODES_LANE = "modes"
#: The worker lane of the motion NLPs (the minimum-time drive, the tracking and bend NLPs).
MOTION_LANE = "motion"

#: Slack when a sampling time is turned into a plan step (s).
_EPS_S = 1e-9


@dataclass(frozen=True)
class HeldMotion:
    """A motion plan the control steps follow until the next one arrives.

    Attributes
    ----------
    context : tuple
        What the plan moves: ``("drive",)`` for the minimum-time drive, else the motion NLP's
        ``(columns, mode)``.
    t0_s : float
        The time of the estimate it was planned from: its first input acts from then.
    plan : MotionPlan or DrivePlan
    step_s : float
        The motion NLP's step (a :class:`MotionPlan` holds one input per step); unused for a
        :class:`DrivePlan`, whose grid is its own.
    q, goal, omega : ndarray
        The configuration, goal and wheel speeds it was planned from (a step whose problem is
        the same as the plan's re-uses it rather than solving it again).
    """

    context: tuple
    t0_s: float
    plan: MotionPlan | DrivePlan
    step_s: float
    q: np.ndarray
    goal: np.ndarray
    omega: np.ndarray

    def age_s(self, t_s: float) -> float:
        """How old the plan is at ``t_s`` (s)."""
        return t_s - self.t0_s

    def v_at(self, t_s: float) -> np.ndarray:
        """The plan's input at simulated time ``t_s``: a drive plan's input then, a motion
        plan's input of that NLP step; zero (rest) after the plan's end."""
        age = max(self.age_s(t_s), 0.0)
        if isinstance(self.plan, DrivePlan):
            return self.plan.v_at(age)
        seq = np.asarray(self.plan.v_sequence)
        k = int((age + _EPS_S) // self.step_s)
        return np.array(seq[k], dtype=float) if k < len(seq) else np.zeros(5)

    def same_problem(self, context: tuple, q: np.ndarray, goal: np.ndarray,
                     omega: np.ndarray) -> bool:
        """Whether a solve now would be the plan's own problem again (nothing it depends on
        changed: a bend the alloy does not yet let move)."""
        return (context == self.context and np.array_equal(self.q, q)
                and np.array_equal(self.goal, goal) and np.array_equal(self.omega, omega))


class JobSlot:
    """At most one job of one kind in flight: :meth:`submit` when :attr:`free`, then
    :meth:`collect` the job once it is ready (which frees the slot)."""

    def __init__(self) -> None:
        self._job: Job[Any] | None = None

    @property
    def free(self) -> bool:
        """No job of this kind in flight."""
        return self._job is None

    def submit(self, worker: Worker, lane: str, t_s: float, fn: Callable[[], Any],
               name: str) -> None:
        """Hand ``fn`` to ``worker`` on ``lane``; the slot must be free."""
        if self._job is not None:
            raise RuntimeError(f"a {name} job is already in flight")
        self._job = worker.submit(lane, t_s, fn, name)

    def collect(self, t_s: float) -> Job[Any] | None:
        """The job in flight once it is ready at ``t_s`` (the slot is then free), else None."""
        job = self._job
        if job is None or not job.ready(t_s):
            return None
        self._job = None
        return job

    def clear(self) -> None:
        """Forget the job in flight (a new task)."""
        self._job = None
