"""The minimum-time rigid drive: against the bang-bang optimum of a pure turn, feasible by its
own rollout, consistent from step to step, the short way round, and failing without raising."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twosr_mpc import InputError
from twosr_mpc.analysis.bounds import rigid_speed_limits
from twosr_mpc.config.suites import find_case
from twosr_mpc.controllers import MPCOptions, MPCPlanner
from twosr_mpc.controllers.mpc.drive import DriveOptions, MinTimeDrive
from twosr_mpc.loop.simulator import run
from twosr_mpc.model.kinematics import get_kinematics
from twosr_mpc.model.modes import RIGID
from twosr_mpc.model.wheels import wheel_functions
from twosr_mpc.plants.thermal import ThermalPlant
from twosr_mpc.simulate import solve

#: The control period the plans hold their first input for (the plant's step).
HOLD_S = 0.02
#: Goal radius in tolerance units.
RHO = 0.8
#: A planned end time may differ from the continuous bang-bang optimum by this much: the
#: piecewise-constant inputs may jump by a_max h per step, so they ramp up a little faster than
#: the continuous optimum (never by more than one step of the ramp).
BANG_BANG_TOL_S = 0.01
#: Rolled out with the same RK4 steps, the plan's end pose lies within the ball to this (in
#: tolerance units) and its wheel speeds and changes within their limits to this (rad/s).
ROLLOUT_TOL = 1e-5
#: After one held step, re-planning from where the plan said the robot would be shortens the
#: plan by the step, to this (s): the plan is a trajectory of the receding problem.
CONSISTENCY_TOL_S = 2e-3
#: The MPC may lose at most this to greedy on a drive (it should win).
TIME_SLACK_S = 1e-6


@pytest.fixture(scope="module")
def drive(robot):
    planner = MinTimeDrive(robot)
    planner.prepare()
    return planner


def _rollout(robot, plan, q0):
    kin = get_kinematics(robot, "exact")
    grid = plan.times_s
    qs = [np.asarray(q0, dtype=float)]
    for k, h in enumerate(np.diff(grid)):
        qs.append(np.asarray(kin.step(qs[-1], RIGID, plan.v_sequence[k], h)).ravel())
    return np.array(qs), np.diff(grid)


def test_pure_turn_matches_the_bang_bang_optimum(robot, drive):
    dphi = 1.0
    q0 = np.array([0.3, 0.3, 0.2, 0.0, 0.0])
    goal = q0 + np.array([0.0, 0.0, dphi, 0.0, 0.0])
    plan = drive.plan(0.0, q0, goal, RHO, np.zeros(4), HOLD_S)
    assert plan is not None, drive.last_stats["rejected"]
    # a pure turn about {b0}: every wheel speed is V[:, r0] r0
    lever = float(np.max(np.abs(np.asarray(wheel_functions(robot)(q0, RIGID))[:, 4])))
    margin = drive.options.speed_margin
    rate = margin * robot.motors.max_wheel_speed_rad_s / lever
    accel = robot.motors.max_wheel_accel_rad_s2 / lever
    angle = dphi - RHO * robot.tolerances.orientation_rad
    ramp = rate / accel
    optimum = ramp + (angle - 0.5 * rate * ramp) / rate  # accelerate, then cruise into the ball
    coarse_step = plan.times_s[-1] - plan.times_s[-2]
    assert optimum - coarse_step <= plan.end_time_s <= optimum + BANG_BANG_TOL_S
    # and no drive can turn faster than the fastest yaw rate the wheels allow (an LP)
    _, yaw_max = rigid_speed_limits(0.0, 0.0, robot)
    assert plan.end_time_s >= angle / yaw_max


@pytest.mark.parametrize("seed", range(4))
def test_plan_is_feasible_by_its_own_rollout(robot, drive, seed):
    rng = np.random.default_rng(seed)
    q0 = np.r_[rng.uniform(0.2, 0.3, 2), rng.uniform(-math.pi, math.pi),
               rng.uniform(-40.0, 40.0, 2)]
    goal = q0 + np.r_[rng.uniform(-0.05, 0.05, 2), rng.uniform(-1.5, 1.5), 0.0, 0.0]
    omega0 = rng.uniform(-2.0, 2.0, 4)
    drive.reset()
    plan = drive.plan(0.0, q0, goal, RHO, omega0, HOLD_S)
    assert plan is not None, drive.last_stats["rejected"]
    assert plan.times_s[1] == pytest.approx(HOLD_S)
    qs, steps = _rollout(robot, plan, q0)
    np.testing.assert_allclose(qs, plan.q_sequence, atol=ROLLOUT_TOL)
    w = np.asarray(robot.weights)
    err = w[:3] * (qs[-1, :3] - goal[:3])
    assert math.hypot(err[0], err[1]) <= RHO + ROLLOUT_TOL
    assert abs(err[2]) <= RHO + ROLLOUT_TOL
    np.testing.assert_array_equal(qs[:, 3:], np.tile(q0[3:], (len(qs), 1)))
    vmat = np.asarray(wheel_functions(robot)(q0, RIGID))
    omega = plan.v_sequence @ vmat.T
    bound = drive.options.speed_margin * robot.motors.max_wheel_speed_rad_s
    assert np.max(np.abs(omega)) <= bound + ROLLOUT_TOL
    change = np.abs(np.diff(np.vstack([omega0, omega]), axis=0))
    assert np.all(change <= robot.motors.max_wheel_accel_rad_s2 * steps[:, None] + ROLLOUT_TOL)


def test_replanning_after_a_step_keeps_the_plan(robot, drive):
    q0 = np.array([0.25, 0.25, -0.5, 10.0, -5.0])
    goal = np.array([0.28, 0.22, 0.4, 10.0, -5.0])
    drive.reset()
    first = drive.plan(0.0, q0, goal, RHO, np.zeros(4), HOLD_S)
    assert first is not None
    omega = np.asarray(wheel_functions(robot)(q0, RIGID)) @ first.v_sequence[0]
    second = drive.plan(HOLD_S, first.q_sequence[1], goal, RHO, omega, HOLD_S)
    assert second is not None and drive.last_stats["warm"]
    assert abs(second.end_time_s - (first.end_time_s - HOLD_S)) <= CONSISTENCY_TOL_S


def test_turns_the_short_way_round(drive):
    q0 = np.array([0.25, 0.25, 3.0, 0.0, 0.0])
    goal = np.array([0.25, 0.25, -3.0, 0.0, 0.0])  # 0.28 rad further on, not 6 rad back
    drive.reset()
    plan = drive.plan(0.0, q0, goal, RHO, np.zeros(4), HOLD_S)
    assert plan is not None
    heading = plan.q_sequence[:, 2]
    assert np.all(np.diff(heading) >= -ROLLOUT_TOL)
    assert heading[-1] == pytest.approx(2 * math.pi - 3.0, abs=0.02)


def test_v_at_follows_the_grid(drive):
    q0 = np.array([0.25, 0.25, 0.0, 0.0, 0.0])
    drive.reset()
    plan = drive.plan(0.0, q0, q0 + np.array([0.05, 0.0, 0.0, 0.0, 0.0]), RHO, None, HOLD_S)
    assert plan is not None
    np.testing.assert_array_equal(plan.v_at(0.0), plan.v_sequence[0])
    np.testing.assert_array_equal(plan.v_at(HOLD_S * 1.001), plan.v_sequence[1])
    np.testing.assert_array_equal(plan.v_at(plan.end_time_s + 1.0), np.zeros(5))


@pytest.mark.parametrize("garbage", ["raise", "nan"])
def test_a_failing_solver_gives_none(robot, garbage):
    def wrapper(solver, args):
        if garbage == "raise":
            raise RuntimeError("injected")
        out = solver(**args)
        out["x"] = out["x"] * np.nan
        return out

    planner = MinTimeDrive(robot, solver_wrapper=wrapper)
    q0 = np.array([0.25, 0.25, 0.0, 0.0, 0.0])
    assert planner.plan(0.0, q0, q0 + 0.01, RHO) is None
    expected = "injected" if garbage == "raise" else "non-finite"
    assert expected in planner.last_stats["rejected"]


@pytest.mark.closed_loop
def test_mpc_falls_back_to_tracking_when_the_drive_fails(robot):
    planner = MPCPlanner(robot)

    def fail(solver, args):
        raise RuntimeError("injected")

    planner.drive.solver_wrapper = fail
    res = run(planner, find_case("random-033", robot), ThermalPlant(robot))
    assert res.success, res.status
    assert planner.drive.last_stats["rejected"].endswith("injected")


@pytest.mark.parametrize("name", ["random-025", "random-033"])
@pytest.mark.closed_loop
def test_mpc_rigid_drive_not_slower_than_greedy(robot, name):
    """The two drives on which the tracking NLP alone ended a control step or two late."""
    task = find_case(name, robot)
    mpc = solve(task, robot, "mpc")
    greedy = solve(task, robot, "greedy")
    assert mpc.success and greedy.success
    assert mpc.task_time_s <= greedy.task_time_s + TIME_SLACK_S
    off = run(MPCPlanner(robot, options=MPCOptions(min_time_drive=False)), task,
              ThermalPlant(robot))
    assert mpc.task_time_s < off.task_time_s


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"horizon": 1}, "horizon must be an integer >= 2"),
    ({"max_iter": 0}, "max_iter must be an integer >= 1"),
    ({"speed_margin": 1.5}, "speed_margin must be in"),
    ({"min_time_s": 2.0, "max_time_s": 1.0}, "min_time_s must be below"),
    ({"input_weight": -1.0}, "input_weight must be"),
])
def test_bad_options(kwargs, match):
    with pytest.raises(InputError, match=match):
        DriveOptions(**kwargs)


def test_bad_plan_arguments(drive):
    q0 = np.zeros(5)
    with pytest.raises(InputError, match="goal_radius"):
        drive.plan(0.0, q0, q0, 0.0)
    with pytest.raises(InputError, match="omega_prev"):
        drive.plan(0.0, q0, q0, RHO, np.array([np.nan, 0.0, 0.0, 0.0]))
    with pytest.raises(InputError, match="hold_s"):
        drive.plan(0.0, q0, q0, RHO, None, 100.0)
