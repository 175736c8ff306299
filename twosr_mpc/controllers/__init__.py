"""Controllers: the paper's greedy Algorithm 1 (the baseline), its weighted variant and the
mixed-integer MPC.

Every planner implements :class:`~twosr_mpc.loop.interfaces.Controller`: it only plans, and it
receives the plant's control period when it is made.
"""

from twosr_mpc.config.params import CONTROL_PERIOD_S, Robot
from twosr_mpc.controllers.greedy import (
    GreedyOptions,
    GreedyPlanner,
    WeightedGreedyOptions,
    WeightedGreedyPlanner,
)
from twosr_mpc.controllers.mpc.planner import MPCOptions, MPCPlanner
from twosr_mpc.errors import InputError
from twosr_mpc.loop.interfaces import Controller

__all__ = ["GREEDY_PLANNERS", "GreedyOptions", "GreedyPlanner", "MPCOptions", "MPCPlanner",
           "PLANNERS", "WeightedGreedyOptions", "WeightedGreedyPlanner", "make_planner"]

#: The planners by name, as the command line offers them (the first is the default).
PLANNERS = ("mpc", "greedy", "greedy-weighted")
#: The baselines: Algorithm 1 and its weighted variant.
GREEDY_PLANNERS = ("greedy", "greedy-weighted")


def make_planner(name: str, robot: Robot, model: str = "exact",
                 dt_s: float = CONTROL_PERIOD_S) -> Controller:
    """A planner by name.

    Parameters
    ----------
    name : {"mpc", "greedy", "greedy-weighted"}
    robot : Robot
        The robot the planner plans for (its model).
    model : {"exact", "paper"}
        The kinematic model it predicts with.
    dt_s : float, optional
        The control period of the plant it will drive (``plant.dt_s``).

    Returns
    -------
    Controller

    Raises
    ------
    InputError
        For an unknown name.
    """
    if name == "greedy":
        return GreedyPlanner(robot, model, dt_s=dt_s)
    if name == "greedy-weighted":
        return WeightedGreedyPlanner(robot, model, dt_s=dt_s)
    if name == "mpc":
        return MPCPlanner(robot, model, dt_s=dt_s)
    raise InputError(f"unknown planner {name!r}: choose one of {', '.join(PLANNERS)}")
