"""The greedy baseline (Algorithm 1) through the ideal kinematic plant."""

from __future__ import annotations

import numpy as np
import pytest

from twosr_mpc import InputError
from twosr_mpc.config.suites import default_suites
from twosr_mpc.config.tasks import Task
from twosr_mpc.controllers import GreedyOptions, GreedyPlanner, make_planner
from twosr_mpc.loop.interfaces import Measurement
from twosr_mpc.loop.simulator import run
from twosr_mpc.model.kinematics import MODELS
from twosr_mpc.model.modes import RIGID
from twosr_mpc.plants.ideal import IdealPlant
from twosr_mpc.simulate import solve

RIGID_STATE = ("rigid", "rigid")
PAPER_TASKS = [t.name for t in default_suites(__import__("twosr_mpc").load_robot())[0].tasks]
#: The simulated time any paper task may take with instant stiffness changes (they take 3-7 s).
MAX_TASK_TIME_S = 60.0


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("name", PAPER_TASKS)
@pytest.mark.closed_loop
def test_greedy_reaches_each_paper_task(robot, model, name):
    task = default_suites(robot)[0].get(name)
    res = solve(task, robot, "greedy", model, max_time_s=MAX_TASK_TIME_S, plant="ideal")
    assert res.success, res.status
    assert res.status == "reached"
    assert res.final_error.within(robot.tolerances)
    assert tuple(res.sigma[-1]) == RIGID
    assert res.mode_sequence[0] == [0, 0] and res.mode_sequence[-1] == [0, 0]
    assert res.stiffness_switches >= 2  # every paper task reshapes a segment
    assert np.all(np.isfinite(res.q))
    # the plant never drove a wheel beyond its limit
    assert np.max(np.abs(res.wheel_speed_rad_s)) <= robot.motors.max_wheel_speed_rad_s * (1 + 1e-9)
    # curvature limits respected everywhere
    assert np.max(np.abs(res.q[:, 3:])) <= robot.geometry.kappa_max_per_m


@pytest.mark.closed_loop
def test_rigid_only_task_needs_no_switch(robot):
    task = Task.from_arrays("drive", [0, 0, 0, 10, -5], [0.03, -0.02, 0.4, 10, -5], robot)
    res = solve(task, robot, "greedy", plant="ideal")
    assert res.success
    assert res.stiffness_switches == 0
    assert res.mode_sequence == [[0, 0]]


@pytest.mark.closed_loop
def test_already_at_target_takes_no_time(robot):
    task = Task.from_arrays("here", [0, 0, 0, 0, 0], [0.001, 0, 0, 0.5, 0], robot)
    res = solve(task, robot, "greedy", plant="ideal")
    assert res.success and res.task_time_s == 0.0 and res.compute_s.size == 0


@pytest.mark.closed_loop
def test_iteration_cap_ends_the_task(robot):
    task = Task.from_arrays("far", [0, 0, 0, 0, 0], [0.5, 0, 0, 30, 30], robot)
    planner = GreedyPlanner(robot, options=GreedyOptions(max_iterations=5))
    res = run(planner, task, IdealPlant(robot, "exact", 0.02))
    assert res.status == "iteration_cap" and not res.success
    assert res.compute_s.size == 6 and len(res.t) == 6


@pytest.mark.closed_loop
def test_time_limit_ends_the_task(robot):
    task = Task.from_arrays("far", [0, 0, 0, 0, 0], [0.5, 0, 0, 30, 30], robot)
    res = solve(task, robot, "greedy", max_time_s=0.5, plant="ideal")
    assert res.status == "max_time" and not res.success
    assert res.t[-1] == pytest.approx(0.5)
    assert np.isnan(res.task_time_s)


def test_keeps_previous_mode_while_it_progresses(robot):
    """The paper's rule: a mode that still reduces the error is not abandoned for a better one."""
    # weighted errors: position 8 mm / 2 mm = 4, curvature 6 / 1 = 6: bending VSS1 promises more,
    # but driving rigidly (the mode the task starts in) still makes good progress
    task = Task.from_arrays("t", [0, 0, 0, 0, 0], [0.008, 0.0, 0.0, 6.0, 0.0], robot)
    q = np.zeros(5)
    sticky = GreedyPlanner(robot, options=GreedyOptions(gain_per_s=2.0, min_progress_per_s=0.2))
    sticky.reset(task)
    assert sticky.candidate(q, (1, 0))[1] < sticky.candidate(q, RIGID)[1]
    assert sticky.make_step(Measurement(0.0, q, RIGID_STATE)).sigma == RIGID
    eager = GreedyPlanner(robot, options=GreedyOptions(gain_per_s=2.0, min_progress_per_s=100.0))
    eager.reset(task)
    assert eager.make_step(Measurement(0.0, q, RIGID_STATE)).sigma == (1, 0)


def test_options_are_validated():
    with pytest.raises(InputError, match="gain_per_s must be a finite number > 0"):
        GreedyOptions(gain_per_s=0.0)
    with pytest.raises(InputError, match="max_iterations must be >= 1"):
        GreedyOptions(max_iterations=0)


def test_unknown_planner(robot):
    with pytest.raises(InputError, match="unknown planner 'astar'"):
        make_planner("astar", robot)


def test_make_step_before_reset(robot):
    with pytest.raises(RuntimeError, match="before reset"):
        GreedyPlanner(robot).make_step(Measurement(0.0, np.zeros(5), RIGID_STATE))
