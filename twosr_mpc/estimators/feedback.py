"""State feedback: the controller acts on the measurement itself."""

from __future__ import annotations

from twosr_mpc.config.tasks import Task
from twosr_mpc.loop.interfaces import Measurement

__all__ = ["StateFeedback"]


class StateFeedback:
    """The estimate is the latest measurement, unchanged.

    Right for the simulator's plants, whose measurement is the exact configuration and each
    segment's stiffness; sensors with noise need an estimator that filters them.
    """

    name = "state_feedback"

    def reset(self, task: Task, y0: Measurement) -> Measurement:
        """Start a new task; the first estimate is the first measurement."""
        return y0

    def make_step(self, y: Measurement) -> Measurement:
        """The estimate after a measurement: the measurement."""
        return y
