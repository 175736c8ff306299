"""The MPC under compute charged in simulated time: its control step calls no solver (the
schedule MILP and the motion NLPs are jobs on the loop's worker), so a solve far longer than the
control period costs no deadline, and the plans it samples meanwhile keep its task time close to
the one with free compute.

The jobs' wall times are replaced by fixed costs on a fake clock (the run is reproducible and
the machine's load does not enter): the schedule takes ``MODES_COST_S`` (15 control periods),
each motion solve ``MOTION_COST_S`` (3); the control steps themselves take no time on it."""

from __future__ import annotations

import numpy as np
import pytest
from fake_clock import FakeClock

from twosr_mpc.config.tasks import Task
from twosr_mpc.controllers.mpc.planner import MPCPlanner
from twosr_mpc.loop import simulator
from twosr_mpc.loop.simulator import run
from twosr_mpc.loop.worker import SimulatedWorker
from twosr_mpc.plants.thermal import ThermalPlant

#: Fake compute of one job per lane (s).
MODES_COST_S = 0.3
MOTION_COST_S = 0.06
COSTS_S = {"modes": MODES_COST_S, "motion": MOTION_COST_S}
#: The task time with the solves that slow may exceed the free-compute time by this fraction
#: (the target of the realtime benchmark, 2 %).
TIME_REL_TOL = 0.02
#: Slack on exact simulated times (s).
TIME_TOL_S = 1e-9


def _short_task(robot) -> Task:
    """A drive of 1 cm and 0.1 rad and a bend of segment 1 to 15 1/m."""
    return Task.from_arrays("bend", [0.25, 0.25, 0.0, 0.0, 0.0], [0.26, 0.25, 0.1, 15.0, 0.0],
                            robot)


@pytest.fixture(scope="module")
def runs(robot):
    """The short task with free compute and with the costed jobs; whether any solver was called
    outside a job."""
    outside: list[str] = []
    inside = [False]
    clock = FakeClock()

    class _CostedWorker(SimulatedWorker):
        def submit(self, lane, t_s, fn, name=""):
            def costed():
                inside[0] = True
                try:
                    clock.now += COSTS_S[lane]
                    return fn()
                finally:
                    inside[0] = False
            return super().submit(lane, t_s, costed, name)

    def watched(planner: MPCPlanner) -> MPCPlanner:
        for part in (planner.drive, planner.motion):
            call = part.solver_wrapper

            def wrapper(solver, args, call=call):
                if not inside[0]:
                    outside.append(solver.name())
                return call(solver, args)
            part.solver_wrapper = wrapper
        solve = planner.scheduler.solve

        def schedule(problem):
            if not inside[0]:
                outside.append("schedule")
            return solve(problem)
        planner.scheduler.solve = schedule  # type: ignore[method-assign]
        return planner

    free = run(MPCPlanner(robot), _short_task(robot), ThermalPlant(robot))
    mp = pytest.MonkeyPatch()
    mp.setattr(simulator, "SimulatedWorker", _CostedWorker)
    try:
        timed = run(watched(MPCPlanner(robot)), _short_task(robot), ThermalPlant(robot),
                    realtime=True, clock=clock)
    finally:
        mp.undo()
    return free, timed, outside


@pytest.mark.closed_loop
def test_no_solver_is_called_in_the_control_step(runs):
    _, timed, outside = runs
    assert outside == []
    assert timed.compute.lanes["modes"]["jobs"] >= 2
    assert timed.compute.lanes["motion"]["jobs"] >= 10


@pytest.mark.closed_loop
def test_solves_longer_than_the_period_miss_no_deadline(runs):
    _, timed, _ = runs
    assert timed.success, timed.status
    assert timed.realtime and timed.deadline_misses == 0
    assert timed.compute.max_s <= TIME_TOL_S  # the control steps took no time on the clock
    lanes = timed.compute.lanes
    assert lanes["modes"]["latency_p50_s"] >= MODES_COST_S - TIME_TOL_S
    assert lanes["motion"]["latency_p50_s"] >= MOTION_COST_S - TIME_TOL_S
    # the plans followed were as old as the solves took, not older than a few of them
    assert timed.compute.plan_age_max_s <= 4 * (MOTION_COST_S + 0.02)
    # the first schedule took 15 ticks: the MPC waited with the heaters off (the drive went on)
    assert 10 <= timed.planner_status["waiting"] <= 20
    setpoint = timed.telemetry["setpoint_c"]
    changed = np.any(setpoint != setpoint[0], axis=1)
    assert changed.any()
    assert timed.t[int(np.argmax(changed))] >= MODES_COST_S - TIME_TOL_S


@pytest.mark.closed_loop
def test_the_drive_starts_before_its_first_plan_and_its_first_schedule(runs):
    """While the first schedule (15 ticks) and the first drive plan (3 ticks) are solved, the
    drive already moves, by the proportional step towards the target: the first command, which
    acts from tick 1, drives; only tick 0 (before any command arrived) rests."""
    _, timed, _ = runs
    assert not timed.v[0].any()
    assert np.all(timed.v[1:3, :2] == 0.0) and np.all(np.any(timed.v[1:3, 2:] != 0.0, axis=1))


@pytest.mark.closed_loop
def test_slow_solves_cost_little_task_time(runs):
    free, timed, _ = runs
    assert free.success and timed.success
    assert timed.task_time_s <= free.task_time_s * (1 + TIME_REL_TOL)


@pytest.mark.closed_loop
@pytest.mark.parametrize("realtime", [False, True])
def test_a_solve_that_raises_is_a_failed_solve_not_a_crash(robot, realtime):
    """A worker job that raises (here every minimum-time drive) is recorded and handled as a
    failed solve: the drive falls back to the tracking NLP and the task is still reached."""
    planner = MPCPlanner(robot)

    def broken(*args, **kwargs):
        raise RuntimeError("drive solver exploded")
    planner.drive.plan = broken  # type: ignore[method-assign]
    task = Task.from_arrays("drive", [0.25, 0.25, 0.0, 0.0, 0.0], [0.27, 0.25, 0.1, 0.0, 0.0],
                            robot)
    res = run(planner, task, ThermalPlant(robot), max_time_s=20.0, realtime=realtime)
    assert res.success, res.status
    assert planner.job_errors and all("drive solver exploded" in e for e in planner.job_errors)


@pytest.mark.closed_loop
def test_a_schedule_solve_that_raises_is_a_failed_solve_not_a_crash(robot):
    """The mode layer's job raising on every solve: each is recorded, no schedule is taken, and
    the planner falls back (shifted plan, then greedy) and still reaches a short bend."""
    planner = MPCPlanner(robot)

    def broken(*args, **kwargs):
        raise RuntimeError("schedule solver exploded")
    planner.scheduler.solve = broken  # type: ignore[method-assign]
    res = run(planner, _short_task(robot), ThermalPlant(robot), max_time_s=600.0, realtime=True)
    assert res.success, res.status
    assert not planner.schedules
    assert planner.job_errors and all(e.startswith("schedule at ") and "exploded" in e
                                      for e in planner.job_errors)
