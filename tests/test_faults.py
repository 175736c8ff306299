"""Injected faults in closed loop, with the MPC (the greedy planner's are in test_plant.py):
each ends in a named status or a recovery, never a hang, a traceback or a NaN, and the
trajectory so far is kept — in the result and in the CLI's JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest

from twosr_mpc.config.tasks import Task
from twosr_mpc.controllers import MPCPlanner
from twosr_mpc.loop.simulator import run
from twosr_mpc.loop.watchdog import ProgressWatchdog, WatchdogOptions
from twosr_mpc.plants.faults import FaultSpec
from twosr_mpc.plants.thermal import PlantOptions, ThermalPlant
from twosr_mpc.simulate import solve

#: Simulated-time caps of the runs (s): a bend needs ~190 s, a drive ~1 s.
BEND_MAX_S = 600.0
DRIVE_MAX_S = 30.0
#: Heavy wheel slip (relative speed noise), five times what the robustness tests use.
HEAVY_SLIP = 0.5


@pytest.fixture(scope="module")
def bend(robot) -> Task:
    return Task.from_arrays("bend", [0.25, 0.25, 0.0, 0.0, 0.0], [0.25, 0.25, 0.0, 15.0, 0.0],
                            robot)


@pytest.fixture(scope="module")
def drive(robot) -> Task:
    return Task.from_arrays("drive", [0.25, 0.25, 0.0, 0.0, 0.0], [0.30, 0.27, 0.3, 0.0, 0.0],
                            robot)


def _kept(res) -> None:
    assert len(res.t) > 1 and len(res.q) == len(res.t)
    for arr in (res.q, res.v, res.wheel_speed_rad_s):
        assert np.all(np.isfinite(arr))


@pytest.mark.parametrize(("fault", "status"), [
    (FaultSpec("heater_open", 0), "heater_fault"),
    (FaultSpec("thermistor_open", 0, 5.0), "thermistor_fault"),
    (FaultSpec("thermistor_stuck", 0, 0.0), "heater_fault"),
])
@pytest.mark.closed_loop
def test_thermal_faults_end_with_a_named_status(robot, bend, fault, status):
    res = solve(bend, robot, "mpc", max_time_s=BEND_MAX_S,
                plant_options=PlantOptions(faults=(fault,)))
    assert res.status == status and not res.success
    assert res.t[-1] < BEND_MAX_S
    _kept(res)


@pytest.mark.closed_loop
def test_thermistor_stuck_once_molten_is_survived(robot, bend):
    """Stuck at the molten reading after the bend: the MPC's own thermal estimate still times
    the cooling, so the task completes (a recovery)."""
    res = solve(bend, robot, "mpc", max_time_s=BEND_MAX_S,
                plant_options=PlantOptions(faults=(FaultSpec("thermistor_stuck", 0, 150.0),)))
    assert res.success, res.status


@pytest.mark.closed_loop
def test_stalled_wheel_of_the_bending_lu_ends_stalled(robot, bend):
    """LU1's wheel is stalled, so Case 1 cannot bend VSS1: the watchdog ends the run (the
    planner's model does not know of the fault), long before the time cap."""
    res = solve(bend, robot, "mpc", max_time_s=BEND_MAX_S,
                plant_options=PlantOptions(faults=(FaultSpec("wheel_stall", 0),)))
    assert res.status == "stalled"
    assert res.t[-1] < 0.5 * BEND_MAX_S
    _kept(res)


@pytest.mark.closed_loop
def test_stalled_wheel_in_a_rigid_drive_is_recovered(robot, drive):
    """Three wheels still span the rigid body's three velocities: the allocation drives on."""
    res = solve(drive, robot, "mpc", max_time_s=DRIVE_MAX_S,
                plant_options=PlantOptions(faults=(FaultSpec("wheel_stall", 1),)))
    assert res.success, res.status
    assert np.all(res.wheel_speed_rad_s[:-1, 1] == 0.0)


@pytest.mark.parametrize("name", ["drive", "bend"])
@pytest.mark.closed_loop
def test_heavy_slip_is_recovered(robot, name, request):
    task = request.getfixturevalue(name)
    res = solve(task, robot, "mpc", max_time_s=BEND_MAX_S,
                plant_options=PlantOptions(slip_sigma=HEAVY_SLIP, seed=4))
    assert res.success, res.status
    assert res.final_error.within(robot.tolerances)


@pytest.mark.closed_loop
def test_every_solver_returning_garbage_still_finishes(robot, bend):
    """Schedule, drive and tracking NLPs all return NaN: the schedule falls back to greedy and
    the motion to its proportional step; the task still completes."""
    planner = MPCPlanner(robot)

    class Garbage:
        def solve(self, problem):
            return None

    def nan_solver(solver, args):
        out = solver(**args)
        out["x"] = out["x"] * np.nan
        return out

    planner.scheduler = Garbage()
    planner.drive.solver_wrapper = nan_solver
    planner.motion.solver_wrapper = nan_solver
    res = run(planner, bend, ThermalPlant(robot), max_time_s=BEND_MAX_S)
    assert res.success, res.status
    assert set(res.planner_status) == {"greedy"}
    _kept(res)


def test_watchdog_ignores_waiting_and_needs_progress_while_moving():
    dog = ProgressWatchdog(WatchdogOptions(window_s=1.0, min_drop=0.1))
    for _ in range(1000):  # waiting (wheels still) never trips it
        assert not dog.update(0.02, 5.0, moving=False)
    assert not any(dog.update(0.02, 5.0 * (0.99 ** k), moving=True) for k in range(200))
    dog.reset()
    trips = [dog.update(0.02, 5.0, moving=True) for _ in range(60)]
    assert trips.index(True) == 50  # one window (1 s) of no progress


def test_watchdog_starts_a_window_for_each_motion_goal():
    """A hybrid plan's single bend takes one curvature away from the task's target (the error to
    the target grows), then a Case-3 bend takes both to it: measured to each motion's own goal,
    with a new window per goal, neither trips the watchdog; the same errors measured to one goal
    did (nominal uniform-007 ended "stalled" 0.12 s into its Case-3 bend)."""
    single = [5.0 + 0.05 * k for k in range(40)]   # 0.8 s away from the target ...
    joint = [7.0 - 0.01 * k for k in range(20)]    # ... then 0.4 s towards it
    one = ProgressWatchdog(WatchdogOptions(window_s=1.0, min_drop=0.1))
    assert any(one.update(0.02, e, moving=True) for e in single + joint)
    dog = ProgressWatchdog(WatchdogOptions(window_s=1.0, min_drop=0.1))
    mid = [4.0 - 0.05 * k for k in range(40)]      # the single bend's error to its own goal
    assert not any(dog.update(0.02, e, moving=True, phase="single") for e in mid)
    assert not any(dog.update(0.02, e, moving=True, phase="joint") for e in joint)
    # a goal that gets no nearer still trips it, one window after it was set
    trips = [dog.update(0.02, 3.0, moving=True, phase="stuck") for _ in range(60)]
    assert trips.index(True) == 50


def test_the_loop_measures_progress_to_the_goal_a_command_names(robot):
    from twosr_mpc.loop.interfaces import Command
    from twosr_mpc.loop.simulator import _motion_goal
    from twosr_mpc.loop.watchdog import MOTION_GOAL

    q = np.array([0.2, 0.3, 0.1, 5.0, -3.0])
    target = np.array([0.25, 0.3, 0.0, 20.0, 10.0])
    goal, key = _motion_goal(Command((1, 0), np.zeros(5)), q, target)
    assert key is None and goal is target
    named = Command((1, 0), np.zeros(5),
                    info={MOTION_GOAL: np.array([np.nan, np.nan, np.nan, 12.3456, np.nan])})
    goal, key = _motion_goal(named, q, target)
    assert goal.tolist() == [0.2, 0.3, 0.1, 12.3456, -3.0]  # no error where it does not aim
    assert key == (None, None, None, 12.346, None)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"window_s": 0.0}, "window_s"),
    ({"min_drop": 1.0}, "min_drop must be in"),
    ({"moving_fraction": -0.1}, "moving_fraction must be in"),
])
def test_watchdog_options_are_validated(kwargs, match):
    from twosr_mpc import InputError

    with pytest.raises(InputError, match=match):
        WatchdogOptions(**kwargs)


@pytest.mark.closed_loop
def test_wall_time_cap_ends_the_run_and_keeps_the_trajectory(robot, bend, cli, tmp_path):
    res = solve(bend, robot, "mpc", max_time_s=BEND_MAX_S, max_wall_s=0.05)
    assert res.status == "wall_time" and not res.success
    _kept(res)
    out = tmp_path / "wall.json"
    code, _, _ = cli("solve", "--case", "paper-1", "--max-wall", "0.05", "--json", str(out))
    assert code == 1 and json.loads(out.read_text())["status"] == "wall_time"
    code, _, err = cli("solve", "--case", "paper-1", "--max-wall", "-1")
    assert code == 2 and "--max-wall must be a finite number > 0" in err
