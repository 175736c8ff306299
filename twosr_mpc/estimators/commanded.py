"""The ideal plant's estimator: its stiffness changes at once, so it is the last command's."""

from __future__ import annotations

from twosr_mpc.config.tasks import Task
from twosr_mpc.loop.interfaces import Command, Estimate, Measurement, exact_q

__all__ = ["CommandedStiffness"]


def _names(sigma: tuple[int, int]) -> tuple[str, str]:
    return ("soft" if sigma[0] else "rigid", "soft" if sigma[1] else "rigid")


class CommandedStiffness:
    """The configuration as measured; each segment's stiffness that of the last command.

    Right only for a plant whose stiffness follows the command at once (the ideal plant); a
    thermal plant needs :class:`~twosr_mpc.estimators.ThermalEstimator`.
    """

    name = "commanded"

    def reset(self, task: Task, y0: Measurement) -> Estimate:
        """Start a new task, both segments rigid."""
        return Estimate(y0.t_s, exact_q(y0, "commanded"), ("rigid", "rigid"), fault=y0.fault)

    def make_step(self, u: Command, y: Measurement) -> Estimate:
        """The measured configuration with the commanded stiffness."""
        sigma = (int(u.sigma[0]), int(u.sigma[1]))
        return Estimate(y.t_s, exact_q(y, "commanded"), _names(sigma), fault=y.fault)
