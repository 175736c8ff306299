"""Solve a pose-shape task by names: a planner, a kinematic model and a plant.

::

    from twosr_mpc import load_robot
    from twosr_mpc.config.suites import find_case
    from twosr_mpc.simulate import solve

    robot = load_robot()
    result = solve(find_case("paper-1", robot), robot, "mpc")

It puts the parts together and hands them to the closed loop,
:func:`twosr_mpc.loop.simulator.run`: the plant first, then the planner with the plant's control
period. ``solve`` and the command line share their defaults (the MPC, the exact model, the
thermal plant, :data:`~twosr_mpc.loop.simulator.DEFAULT_MAX_TIME_S`).
"""

from __future__ import annotations

from twosr_mpc.config.params import Robot
from twosr_mpc.config.tasks import Task
from twosr_mpc.controllers import PLANNERS, make_planner
from twosr_mpc.loop.result import RunResult
from twosr_mpc.loop.simulator import DEFAULT_MAX_TIME_S, run
from twosr_mpc.plants import PLANTS, PlantOptions, make_plant

__all__ = ["solve"]


def solve(
    task: Task,
    robot: Robot,
    planner: str = PLANNERS[0],
    model: str = "exact",
    max_time_s: float = DEFAULT_MAX_TIME_S,
    plant: str = PLANTS[0],
    plant_options: PlantOptions | None = None,
    max_wall_s: float | None = None,
    true_robot: Robot | None = None,
    realtime: bool = False,
) -> RunResult:
    """Solve a pose-shape task with a named planner through a named plant.

    Parameters
    ----------
    task : Task
    robot : Robot
        The controller's robot (its model, and its estimator's).
    planner : {"mpc", "greedy"}
        The planner (:func:`~twosr_mpc.controllers.make_planner`); the MPC by default, as on
        the command line.
    model : {"exact", "paper"}
        The kinematic model of the plant and the planner.
    max_time_s : float
        Simulated time limit (s).
    plant : {"thermal", "ideal"}
        The plant (:func:`~twosr_mpc.plants.make_plant`).
    plant_options : PlantOptions, optional
        Settings of the plant (control period, slip, faults).
    max_wall_s : float, optional
        Wall-clock cap of the run (s).
    true_robot : Robot, optional
        The plant's robot, the truth (default: ``robot``). The result's ``true_robot`` records
        how it differs from the controller's.
    realtime : bool
        Charge the controller's compute in simulated time (:func:`twosr_mpc.loop.simulator.run`):
        a command reaches the plant at the first control tick after its computation ends.

    Returns
    -------
    RunResult
        See :func:`twosr_mpc.loop.simulator.run` for the statuses.
    """
    truth = robot if true_robot is None else true_robot
    the_plant = make_plant(truth, model, plant, plant_options)
    controller = make_planner(planner, robot, model, dt_s=the_plant.dt_s)
    return run(controller, task, the_plant, max_time_s, max_wall_s=max_wall_s, realtime=realtime)
