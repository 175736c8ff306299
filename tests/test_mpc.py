"""The MPC in closed loop through the thermal plant: it reaches the paper's tasks, with and
without wheel slip, never slower and never with more switches than the greedy baseline, and its
fall-backs keep it going when a solver fails."""

from __future__ import annotations

import numpy as np
import pytest

from twosr_mpc import InputError
from twosr_mpc.config.suites import find_case
from twosr_mpc.config.tasks import Task
from twosr_mpc.controllers import MPCOptions, MPCPlanner
from twosr_mpc.controllers.mpc.motion import MotionPlan
from twosr_mpc.loop.interfaces import Command
from twosr_mpc.loop.simulator import run
from twosr_mpc.plants.thermal import PlantOptions, ThermalPlant
from twosr_mpc.simulate import solve

PAPER = [f"paper-{i}" for i in range(1, 6)]
#: Slip used for the robustness runs (relative wheel-speed noise).
SLIP_SIGMA = 0.1
#: The planned controller may lose at most this to greedy on a task (it should win).
TIME_SLACK_S = 1e-6


@pytest.mark.parametrize("name", PAPER)
@pytest.mark.closed_loop
def test_mpc_reaches_paper_task_and_beats_greedy(robot, paper_run, name):
    """Never slower and never more switches than either greedy baseline (so than the faster)."""
    res = paper_run(name, "mpc")
    assert res.success, res.status
    assert res.final_error.within(robot.tolerances)
    assert res.stiffness[-1] == ("rigid", "rigid")
    for planner in ("greedy", "greedy-weighted"):
        greedy = paper_run(name, planner)
        assert greedy.success and greedy.planner == planner
        assert res.task_time_s <= greedy.task_time_s + TIME_SLACK_S, planner
        assert res.stiffness_switches <= greedy.stiffness_switches, planner
    assert res.planner_status.get("greedy", 0) == 0
    assert np.all(np.isfinite(res.v))
    assert res.part_molten_moves == 0  # nothing moved while a segment was part-molten
    assert max(res.heater_switches) <= MPC_HEATER_SWITCHES_PER_SEGMENT


#: Under the camera the MPC may take at most this much longer than with the exact
#: configuration (the issue's median target, here on one task and seed).
CAMERA_TIME_RATIO = 1.05


@pytest.mark.closed_loop
def test_mpc_reaches_a_paper_task_under_the_camera(robot, paper_run):
    """paper-1 with the camera of the robot file's [sensors] (seed 0): reached, judged on the
    truth, within 1.05 x its time with the exact configuration; the estimate at the end within
    the tolerances too, and nothing moved while a segment was part-molten."""
    ideal = paper_run("paper-1", "mpc")
    res = solve(find_case("paper-1", robot), robot, "mpc",
                plant_options=PlantOptions(sensors="paper", seed=0))
    assert res.success, res.status
    assert res.sensors == "paper" and res.final_error.within(robot.tolerances)
    assert res.estimated_final_error is not None
    assert res.estimated_final_error.within(robot.tolerances)
    assert res.task_time_s <= CAMERA_TIME_RATIO * ideal.task_time_s
    assert res.part_molten_moves == 0 and res.planner_status.get("greedy", 0) == 0
    assert max(res.heater_switches) <= MPC_HEATER_SWITCHES_PER_SEGMENT


#: The MPC's heater-switch bound on these tasks: one heating cycle a segment, and a heater
#: switches once per intended transition (the latch), so on and off at most.
MPC_HEATER_SWITCHES_PER_SEGMENT = 2
#: The issue's per-pair limit on a sampled true robot: 1.15 x the oracle run (the MPC given the
#: true robot as its model), which takes 305.6 s on sampled robot 3's paper-4.
SAMPLED_ROBOT_3_PAPER_4_S = 1.15 * 305.6
#: The room of the failure the estimator must survive: 4.4 C colder than the robot file's.
COLD_ROOM_C = 17.6


@pytest.mark.closed_loop
def test_mpc_on_a_colder_room_than_its_model(robot):
    """The controller keeps the robot file (22 C); the robot's room is 17.6 C. Blind to it (the
    old open-loop copy of the model) the run fails with a named fault long before its time
    limit; with the thermistors (the default estimator adapts the room from the first reading)
    it reaches, switching each heater only on and off."""
    import dataclasses

    from twosr_mpc.controllers import make_planner
    from twosr_mpc.estimators import OpenLoopThermal

    cold = dataclasses.replace(robot, thermal=dataclasses.replace(robot.thermal,
                                                                  ambient_c=COLD_ROOM_C))
    task = find_case("paper-1", robot)
    res = solve(task, robot, "mpc", true_robot=cold)
    assert res.success, res.status
    assert max(res.heater_switches) <= MPC_HEATER_SWITCHES_PER_SEGMENT
    assert res.true_robot["ambient_c"] == pytest.approx(COLD_ROOM_C)
    plant = ThermalPlant(cold)
    blind = run(make_planner("mpc", robot, dt_s=plant.dt_s), task, plant,
                estimator=OpenLoopThermal(robot))
    assert not blind.success and blind.status in ("stalled", "transition_timeout")
    assert blind.t[-1] < 0.5 * 3600.0


#: The slip runs: the two-segment task of the hybrid plan (the example test mpc_under_slip runs
#: the one-segment paper-1 under slip, on two seeds).
SLIP_TASKS = ("paper-3",)


@pytest.mark.parametrize("name", SLIP_TASKS)
@pytest.mark.closed_loop
def test_mpc_reaches_paper_task_with_slip(robot, name):
    options = PlantOptions(slip_sigma=SLIP_SIGMA, seed=3)
    res = solve(find_case(name, robot), robot, "mpc", plant_options=options)
    assert res.success, res.status
    assert res.final_error.within(robot.tolerances)


@pytest.mark.closed_loop
def test_mpc_with_the_paper_model(robot):
    res = solve(find_case("paper-2", robot), robot, "mpc", model="paper")
    assert res.success and res.model == "paper"


class _FailingScheduler:
    """A mode-layer solver that fails from its n-th solve on."""

    def __init__(self, works: int) -> None:
        from twosr_mpc.controllers.mpc.schedule import ScheduleSolver

        self._real = ScheduleSolver()
        self.works = works
        self.calls = 0

    def solve(self, problem):
        self.calls += 1
        return self._real.solve(problem) if self.calls <= self.works else None


def _short_task(robot) -> Task:
    return Task.from_arrays("bend", [0.25, 0.25, 0.0, 0.0, 0.0], [0.26, 0.25, 0.1, 15.0, 0.0],
                            robot)


@pytest.mark.closed_loop
def test_schedule_failure_falls_back_to_the_previous_plan(robot):
    """With the schedule failing after its first solve the shifted plan carries the task (the
    fall-back to greedy after ``stuck_after_s`` of failures is put out of reach here)."""
    sched = _FailingScheduler(works=1)
    planner = MPCPlanner(robot, options=MPCOptions(stuck_after_s=1e6), scheduler=sched)
    res = run(planner, _short_task(robot), ThermalPlant(robot))
    assert res.success, res.status
    assert res.planner_status.get("shifted", 0) > 0
    assert res.planner_status.get("greedy", 0) == 0


@pytest.mark.closed_loop
def test_schedule_failure_from_the_start_falls_back_to_greedy(robot):
    planner = MPCPlanner(robot, scheduler=_FailingScheduler(works=0))
    res = run(planner, _short_task(robot), ThermalPlant(robot))
    assert res.success, res.status
    assert res.planner_status.get("greedy", 0) > 0
    assert "mpc" not in res.planner_status


@pytest.mark.closed_loop
def test_non_finite_motion_never_reaches_the_plant(robot, monkeypatch):
    planner = MPCPlanner(robot)
    nan5 = np.full(5, np.nan)

    def broken(*args, **kwargs):
        return MotionPlan(nan5, np.full((1, 5), np.nan), np.full((2, 5), np.nan), "solved",
                          0.0, np.nan)

    monkeypatch.setattr(planner.motion, "plan", broken)
    res = run(planner, _short_task(robot), ThermalPlant(robot), max_time_s=30.0)
    assert np.all(np.isfinite(res.v)) and np.all(np.isfinite(res.q))
    assert res.status == "max_time"  # it cannot move, and it says so by running out of time


def test_options_are_validated():
    with pytest.raises(InputError, match="replan_period_s must be a finite number > 0"):
        MPCOptions(replan_period_s=0.0)
    with pytest.raises(InputError, match="pose_margin must be in"):
        MPCOptions(pose_margin=1.5)


@pytest.mark.closed_loop
def test_make_step_before_reset(robot):
    from twosr_mpc.loop.interfaces import Estimate

    with pytest.raises(RuntimeError, match="before reset"):
        MPCPlanner(robot).make_step(Estimate(0.0, np.zeros(5), ("rigid", "rigid")))


@pytest.mark.parametrize(("k_start", "k_target"), [
    ((-55.2, 3.4), (-4.9, -52.5)),   # only VSS1 first keeps the LUs apart
])
@pytest.mark.closed_loop
def test_bend_order_keeps_the_lus_apart(robot, k_start, k_target):
    """Bending the segments one after the other in the other order would curl the LU blocks into
    each other: the MPC asks the mode layer for the safe order and reaches the task; made to
    take the other order (with no joint or hybrid plan, which check their own bends) it
    collides."""
    task = Task.from_arrays("order", [0.25, 0.25, 0.0, *k_start], [0.26, 0.24, 0.2, *k_target],
                            robot)
    planner = MPCPlanner(robot)
    res = run(planner, task, ThermalPlant(robot), max_time_s=1500.0)
    assert planner._safe_first(task.start_q) == 0
    assert res.success, res.status
    free = MPCPlanner(robot)
    free._safe_first = lambda q: 1  # type: ignore[method-assign]
    free._hybrid_times = lambda q: (None, None)  # type: ignore[method-assign]
    free._joint_time_s = lambda q: None  # type: ignore[method-assign]
    assert run(free, task, ThermalPlant(robot), max_time_s=1500.0).status == "lu_collision"


def test_a_hybrid_single_bend_must_stay_clear_of_collision_a_tolerance_past_its_goal(robot):
    """uniform-053 under the camera (seed 2): the hybrid plan bent VSS2 alone from 28.1 to its
    goal of -59.6 1/m, the last free curvature before the LUs touch; the bend ended 0.4 1/m
    past it (the tolerance allows 1) and collided. The path up to the goal is free, the path a
    tolerance further is not: the MPC no longer plans that single bend."""
    from twosr_mpc.model.collision import self_collision

    task = find_case("uniform-053", robot)
    planner = MPCPlanner(robot)
    planner.reset(task)
    q = np.array(task.start_q, dtype=float)
    mid = q.copy()
    mid[4] = planner._case3.partner(float(q[3]), float(task.target_q[4]), float(task.target_q[3]))
    assert planner._path_free(q, mid)
    tol = task.tol(robot).curvature_per_m
    past = [mid + np.array([0, 0, 0, 0, s]) for s in np.linspace(0.0, -tol, 11)]
    assert any(self_collision(p, robot) is not None for p in past)
    assert planner._hybrid_goal(q, 1) is None


#: Curvature error of the untouched segment, as a fraction of the tolerance: beyond the MPC's
#: curvature margin (0.9) yet within the tolerance, so the task is reached without reshaping it.
PASSING_FRACTION = 0.96


@pytest.mark.closed_loop
def test_a_rigid_segment_within_tolerance_is_not_reshaped(robot):
    """Like random task uniform-013 (VSS1 off by 0.96 1/m): the MPC used to heat, bend and cool
    VSS1 as well, four switches where greedy needs two."""
    tol = robot.tolerances.curvature_per_m
    task = Task.from_arrays("nearly", [0.25, 0.25, 0.0, -20.0, 5.0],
                            [0.26, 0.24, 0.2, -20.0 + PASSING_FRACTION * tol, 15.0], robot)
    res = run(MPCPlanner(robot), task, ThermalPlant(robot), max_time_s=600.0)
    assert res.success, res.status
    assert res.stiffness_switches == 2
    assert all(s[0] == "rigid" for s in res.stiffness)
    greedy = solve(task, robot, "greedy")
    assert greedy.success and res.task_time_s <= greedy.task_time_s + TIME_SLACK_S


def _kinds_plan(first: int, joint: bool = False, hybrid: int | None = None,
                drive_before: bool = False):
    """A schedule of two cycles, segment ``first`` bending first."""
    from twosr_mpc.controllers.mpc.schedule import Cycle, Schedule

    early = Cycle(heat_on_s=0.0, bend_at_s=50.0, bend_s=2.0, heat_off_s=52.0)
    late = Cycle(heat_on_s=0.0, bend_at_s=100.0, bend_s=2.0, heat_off_s=102.0)
    cycles = (early, late) if first == 0 else (late, early)
    return Schedule(((cycles[0],), (cycles[1],)), ((drive_before,), (drive_before,)), 0.0,
                    5.0 if drive_before else 0.0, 190.0, 190.0, "optimal", joint=joint,
                    hybrid=hybrid)


@pytest.mark.parametrize(("first", "joint", "hybrid", "kappa", "expected"), [
    (1, False, None, (0.0, 0.0), (True, False)),   # 1 bends first: 0 anchors it, kept warm
    (0, False, None, (0.0, 0.0), (False, False)),  # 0 bends first: nothing to anchor
    (1, True, None, (0.0, 0.0), (False, False)),   # Case 3 together: no anchor
    (1, False, 1, (0.0, 0.0), (True, False)),      # 1's single bend of a hybrid plan to come
    (1, False, 1, (15.0, 0.0), (False, False)),    # ... done: the curvatures differ as the
])                                                 # target's (15, 0) do
def test_an_anchor_is_kept_warm_below_the_solidus_until_it_is_free(
        robot, first, joint, hybrid, kappa, expected):
    """On a true robot that melts later and heats its other segment faster than its model
    (sampled robot 2: latent heat x 1.13, loss x 0.76), segment 1 of paper-3 crossed its solidus
    before segment 0's single bend: no plan was feasible any more, the MPC fell back to greedy
    and took 748 s with 6 switches of each heater (the oracle: ~316 s). A segment the plan heats
    while it must still anchor the other's bend now heats only to the warm set-point."""
    from twosr_mpc.loop.interfaces import Estimate

    planner = MPCPlanner(robot)
    planner.reset(_short_task(robot))
    planner._plan = _kinds_plan(first, joint, hybrid)
    q = np.array([0.25, 0.25, 0.0, *kappa])
    x = Estimate(50.0, q, ("rigid", "transitioning"))
    planner._heater = (0, 1)
    heater = [1, 1]
    warm = planner._keep_warm(x, q, heater, (True, True), False)
    assert warm == expected
    assert heater == [0 if expected[0] else 1, 1]
    # the other segment done: nothing to anchor
    heater = [1, 1]
    assert planner._keep_warm(x, q, heater, (True, False), False) == (False, False)
    assert heater == [1, 1]


def test_a_segment_free_to_melt_is_heated_at_once(robot):
    """Sampled robot 0, uniform-003: the plan heated segment 1 to be molten just as segment 0,
    its anchor, turned rigid; the robot melted it 0.36 s later, and a segment held molten for
    only a few seconds solidifies up to 0.4 s slower (the heater's overshoot has not settled).
    Greedy, which heats it at once, was 0.7 s faster. A solid segment the plan still bends and
    heats later, and that anchors nothing any more, is now heated at once."""
    from twosr_mpc.controllers.mpc.schedule import Cycle, Schedule
    from twosr_mpc.loop.interfaces import Estimate

    planner = MPCPlanner(robot)
    planner.reset(_short_task(robot))
    later = Cycle(heat_on_s=80.0, bend_at_s=130.0, bend_s=2.0, heat_off_s=132.0)
    first = Cycle(heat_on_s=0.0, bend_at_s=60.0, bend_s=2.0, heat_off_s=62.0)

    def plan(cycles0: tuple, drive_before: bool = False) -> Schedule:
        return Schedule((cycles0, (later,)), (tuple(False for _ in cycles0), (drive_before,)),
                        60.0, 5.0 if drive_before else 0.0, 200.0, 200.0, "optimal")

    planner._plan, planner._t_plan = plan(()), 0.0
    q = np.array([0.25, 0.25, 0.0, 15.0, 0.0])
    x = Estimate(50.0, q, ("transitioning", "rigid"))  # segment 0 bent, solidifying
    planner._x, planner._heater = x, (0, 0)
    assert planner._plan.heater(50.0) == (0, 0)
    assert planner._heaters(x, q, (False, True), False) == [0, 1]
    # segment 0 still to bend first: segment 1 anchors it and waits for its planned time
    planner._plan = plan((first,))
    x = Estimate(50.0, q, ("soft", "rigid"))
    planner._x, planner._heater = x, (1, 0)
    assert planner._heaters(x, q, (True, True), False) == [1, 0]
    # the body still drives before segment 1's cycle: it stays solid too
    planner._plan = plan((), drive_before=True)
    x = Estimate(50.0, q, ("rigid", "rigid"))
    planner._x, planner._heater = x, (0, 0)
    assert planner._heaters(x, q, (False, True), True) == [0, 0]


#: How closely the MPC's prediction of a bend's coast (the curvature still travelled once the
#: wheels are told to stop) must match the plant's, relative.
COAST_REL_TOL = 0.15


def test_a_bend_ends_where_the_segment_comes_to_rest(robot):
    """The motors spin down at their acceleration limit, so a curvature moves on for a few
    steps after a bend is told to stop: about 0.9 1/m from full speed, most of the tolerance.
    The MPC judges a bend done by where the segment will come to rest (and then switches its
    heater off), not by where it is: it used to stop a step or two late and lose 0.02-0.04 s to
    greedy on one-segment tasks. Its prediction, from the last step's measured change, is
    checked against the plant's own coast."""
    from twosr_mpc.model.wheels import wheel_functions

    planner = MPCPlanner(robot)
    planner.reset(_short_task(robot))
    v = np.array([0.0, 0.1, 0.0, 0.0, 0.0])  # LU 2 at about its wheels' limit: a Case-1 bend
    omega = np.asarray(wheel_functions(robot)(np.zeros(5), (0, 1))) @ v

    def coasts(steps: int) -> tuple[float, float]:
        """Bend for ``steps`` from rest, then stop: the predicted and the plant's coast."""
        plant = ThermalPlant(robot)
        plant.reset(np.array([0.25, 0.25, 0.0, 0.0, 0.0]))
        while plant.stiffness[1] != "soft":
            y = plant.make_step(Command((0, 1), np.zeros(5)))
        for _ in range(steps):
            y_before, y = y, plant.make_step(Command((0, 1), v))
        planner._sent.append(v)  # the command acting in the last step
        planner._q_prev, planner._omega = np.asarray(y_before.q), omega
        predicted = planner._coast(np.asarray(y.q))
        assert predicted[0] == 0.0
        kappa_stop = float(y.q[4])
        for _ in range(20):
            y = plant.make_step(Command((0, 1), np.zeros(5)))
        return float(predicted[1]), float(y.q[4]) - kappa_stop

    assert not planner._coast(np.zeros(5)).any()  # no step seen yet
    predicted, coast = coasts(10)  # at full speed
    assert coast > 0.5
    assert abs(predicted - coast) <= COAST_REL_TOL * coast
    # just started (the wheels still speeding up): never more than the plant's, or the bend
    # would stop short (after the estimator's retry a bend starts from rest at full command)
    predicted, coast = coasts(2)
    assert 0.0 <= predicted <= coast * (1 + COAST_REL_TOL)
    # a bend asked of a segment the alloy does not yet let move: nothing turns, nothing coasts
    planner._q_prev = np.array([0.25, 0.25, 0.0, 0.0, 0.0])
    assert not planner._coast(planner._q_prev).any()
    planner._sent.append(np.zeros(5))  # at rest nothing coasts
    assert not planner._coast(np.array([0.25, 0.25, 0.0, 0.0, 1.0])).any()


@pytest.mark.parametrize(("kappa", "coast", "done"), [
    (13.0, 0.0, False),   # at rest 2 1/m short: bend on
    (14.5, 0.0, True),    # at rest within the margin (0.9 of the 1 1/m tolerance): done
    (13.0, 1.7, True),    # will rest 0.3 short, inside the goal ball (0.4): done now
    (13.0, 1.4, False),   # will rest 0.6 short: within the margin, but short of the ball
    (14.5, 1.2, True),    # will rest 0.7 past the target, within the margin: done
    (14.5, 2.0, False),   # ... 1.5 past, beyond the margin: it must come back
])
def test_a_bend_under_way_is_judged_where_it_will_rest(robot, kappa, coast, done, monkeypatch):
    """A segment being bent is done once its predicted rest is within the motion's goal ball,
    or past the target but within the margin (moving on only takes it further); at rest,
    within the margin."""
    planner = MPCPlanner(robot)
    planner.reset(_short_task(robot))  # target curvatures (15, 0), tolerance 1 1/m
    monkeypatch.setattr(planner, "_coast", lambda q: np.array([coast, 0.0]))
    q = np.array([0.26, 0.25, 0.1, kappa, 0.0])
    (bend0, bend1), _ = planner._needs(q, ("soft", "rigid"))
    assert bend0 is (not done)
    assert bend1 is False


@pytest.mark.parametrize(("kappa", "sigma", "stiffness", "done"), [
    (14.5, 0.0, "soft", True),     # 0.5 short, exact: within the margin (0.9)
    (14.5, 0.19, "soft", True),    # 0.5 + 2 x 0.19 = 0.88: within it with confidence
    (14.5, 0.25, "soft", False),   # 0.5 + 2 x 0.25 = 1.00: not confidently: bend on
    (14.05, 0.02, "rigid", True),  # a rigid segment: 0.95 + 2 x 0.02 within the tolerance
    (14.05, 0.05, "rigid", False),  # 0.95 + 2 x 0.05 beyond it: it needs a bend
])
def test_on_an_estimate_a_segment_at_rest_is_done_only_with_confidence(robot, kappa, sigma,
                                                                       stiffness, done):
    """On an estimate a curvature at rest is done once its error plus DECISION_Z of its
    standard deviation is within the margin (the tolerance itself for a segment that is not
    soft); with the exact configuration, the plain rule."""
    planner = MPCPlanner(robot)
    planner.reset(_short_task(robot))  # target curvatures (15, 0), tolerance 1 1/m
    planner._sigma = np.array([0.0, 0.0, 0.0, sigma, 0.0])
    q = np.array([0.26, 0.25, 0.1, kappa, 0.0])
    (bend0, bend1), _ = planner._needs(q, (stiffness, "rigid"))
    assert bend0 is (not done)
    assert bend1 is False


def test_on_an_estimate_the_pose_is_done_only_with_confidence(robot):
    """The pose is done once its error plus DECISION_Z sigma is within the pose margin (half
    the tolerances, 1 mm and 0.01 rad)."""
    planner = MPCPlanner(robot)
    task = _short_task(robot)
    planner.reset(task)
    q = task.target_q.copy()
    q[0] -= 0.0007  # 0.7 mm off in x
    assert planner._needs(q, ("rigid", "rigid"))[1] is False
    planner._sigma = np.array([1e-4, 2e-4, 0.0, 0.0, 0.0])  # 0.7 + 2 x 0.2 mm > 1 mm
    assert planner._needs(q, ("rigid", "rigid"))[1] is True


@pytest.mark.parametrize(("kappa", "done"), [
    ((12.86, -1.42), False),  # rests 1.40 and 0.68 short: one within the margin, bend both on
    ((13.40, -0.90), False),  # rests 0.86 and 0.16 short: within the margin, but not centred
    ((13.90, -0.38), True),   # rests 0.36 short and 0.36 past: centred, both done
])
def test_a_case_3_bend_ends_for_both_segments_together(robot, kappa, done, monkeypatch):
    """Sampled robot 0, uniform-001: a Case-3 bend moves both curvatures alike, here with a
    difference 0.72 1/m off the target's. Judged one by one, segment 1 was done while segment
    0 was not: its heater went off, and segment 0 needed a bend of its own once segment 1 was
    solid again (354 s against 219 s). It is done for both once both will rest within the
    margin with their mean error in the goal ball: the two errors centred, not one left at the
    margin's edge (paper-3's 0.80 1/m)."""
    planner = MPCPlanner(robot)
    planner.reset(_short_task(robot))  # target curvatures (15, 0), tolerance 1 1/m
    monkeypatch.setattr(planner, "_coast", lambda q: np.array([0.744, 0.744]))
    planner._sent.append(np.array([0.1, 0.1, 0.0, 0.0, 0.0]))  # a Case-3 bend under way
    q = np.array([0.26, 0.25, 0.1, *kappa])
    (bend0, bend1), _ = planner._needs(q, ("soft", "soft"))
    assert bend0 is bend1 is (not done)



@pytest.mark.parametrize(("hybrid", "stiffness", "bend_on"), [
    (0, ("soft", "rigid"), True),      # 0's single bend: on to the curvature difference
    (None, ("soft", "rigid"), False),  # one after the other: 0 is done at its own target
    (1, ("soft", "rigid"), False),     # the single bend is 1's: 0's own target rules
])
def test_a_single_bend_goes_on_past_its_own_target_to_the_difference(
        robot, hybrid, stiffness, bend_on, monkeypatch):
    """Uniform-026: the curvatures change by -25.2 and +2.0 1/m. The hybrid plan bends segment
    0 alone by the difference, -27.2, then both together by +2.0; on its way segment 0 passes
    its own target, where it was judged done: the bend ended there, the plan fell back to one
    bend after the other, and the task took 281.7 s instead of 255.3 s."""
    planner = MPCPlanner(robot)
    task = Task.from_arrays("opposite", [0.25, 0.25, 0.0, 4.0, -3.0],
                            [0.26, 0.25, 0.1, -21.0, -1.0], robot)
    planner.reset(task)
    planner._plan = None if hybrid is None else _kinds_plan(0, hybrid=hybrid)
    # resting where the wheels stop: on segment 0's own target, the difference 2 1/m short
    monkeypatch.setattr(planner, "_coast", lambda q: np.array([-0.4, 0.0]))
    q = np.array([0.25, 0.25, 0.0, -20.6, -3.0])
    (bend0, bend1), _ = planner._needs(q, stiffness)
    assert bend0 is bend_on
    assert bend1 is True  # segment 1 has its 2 1/m still to go


def test_a_bend_the_alloy_refused_is_asked_again_every_step(robot):
    """The estimator calls a segment soft after its dwell; when the bend asked of it moves
    nothing it calls it transitioning again for a retry period. Sampled robot 3's segment ends
    melted 10 s after its thermistor: the MPC asked for the bend once a second and started it
    up to 0.9 s after the alloy let it; greedy, which keeps its chosen mode while a segment
    transitions, asks every step. The MPC now keeps a segment it was told is soft, with its
    heater on, soft until the heater goes off or the segment is rigid."""
    from twosr_mpc.loop.interfaces import Estimate

    planner = MPCPlanner(robot)
    planner.reset(_short_task(robot))
    q = np.array([0.25, 0.25, 0.0, 0.0, 0.0])
    planner._heater = (1, 0)
    # never called soft in this melt: transitioning stays transitioning
    x = Estimate(80.0, q, ("transitioning", "rigid"))
    assert planner._acting(x) is x
    assert planner._acting(Estimate(85.0, q, ("soft", "rigid"))).stiffness == ("soft", "rigid")
    acting = planner._acting(Estimate(85.02, q, ("transitioning", "rigid")))
    assert acting.stiffness == ("soft", "rigid") and acting.t_s == 85.02
    planner._heater = (0, 0)  # the bend done, heater off: the estimator's word again
    x = Estimate(86.0, q, ("transitioning", "rigid"))
    assert planner._acting(x) is x
    planner._heater = (1, 0)  # a new melt starts from nothing
    assert planner._acting(Estimate(300.0, q, ("transitioning", "rigid"))).stiffness == (
        "transitioning", "rigid")


@pytest.mark.closed_loop
def test_on_a_robot_unlike_its_model_the_mpc_keeps_one_heating_cycle_per_segment(robot):
    """Sampled true robot 3 (room 16.7 C, latent heat x 1.12, alloy x 0.88), paper-4: without
    the warm anchor the MPC's plan went infeasible, the greedy fall-back ran segment 0 through a
    second cycle (4 switches) and the task took 396 s; now one cycle each, the anchor solid
    throughout."""
    from twosr_mpc.config.variation import sample_robot

    res = solve(find_case("paper-4", robot), robot, "mpc", true_robot=sample_robot(robot, 3))
    assert res.success, res.status
    assert max(res.heater_switches) <= MPC_HEATER_SWITCHES_PER_SEGMENT
    assert res.part_molten_moves == 0
    assert res.planner_status.get("greedy", 0) == 0
    assert res.task_time_s < SAMPLED_ROBOT_3_PAPER_4_S


def test_a_bend_names_its_goal_for_the_watchdog(robot):
    """A hybrid plan's single bend aims at the curvature difference, not at the task's target:
    the command names that goal (the curvature it aims at, NaN elsewhere) for the loop's
    progress watchdog; at rest it names none."""
    from twosr_mpc.loop.interfaces import Estimate
    from twosr_mpc.loop.watchdog import MOTION_GOAL

    planner = MPCPlanner(robot)
    task = Task.from_arrays("hybrid", [0.25, 0.25, 0.0, -10.0, 20.0],
                            [0.25, 0.25, 0.0, -30.0, -25.0], robot)
    planner.reset(task)
    planner._plan = _kinds_plan(0, hybrid=0)
    q = np.asarray(task.start_q, dtype=float)
    v, goal, _ = planner._move(q, Estimate(50.0, q, ("soft", "rigid")), (True, True), False)
    assert np.isnan(goal[[0, 1, 2, 4]]).all()
    # the single bend ends where kappa_0 - kappa_1 is the target's -30 - (-25) = -5
    assert goal[3] == pytest.approx(20.0 - 5.0)
    assert v[0] != 0.0
    v, goal, _ = planner._move(q, Estimate(50.0, q, ("transitioning", "rigid")),
                               (True, True), False)
    assert goal is None and not v.any()
    assert MOTION_GOAL == "motion_goal"


def test_a_soft_request_is_never_taken_back_and_a_warm_one_stays_warm(robot):
    """Once asked to melt a segment is not kept warm again (two more switches); one kept warm
    stays warm while the plan still runs its cycle later, and while the body drives first."""
    from twosr_mpc.loop.interfaces import Estimate

    planner = MPCPlanner(robot)
    planner.reset(_short_task(robot))
    planner._plan = _kinds_plan(1)
    q = np.array([0.25, 0.25, 0.0, 0.0, 0.0])
    x = Estimate(50.0, q, ("rigid", "transitioning"))
    planner._heater = (1, 1)
    heater = [1, 1]
    assert planner._keep_warm(x, q, heater, (True, True), False) == (False, False)
    assert heater == [1, 1]
    planner._heater, planner._warm = (0, 1), (True, False)
    heater = [0, 1]  # the plan heats segment 0 later
    assert planner._keep_warm(x, q, heater, (True, True), False) == (True, False)
    assert heater == [0, 1]
    planner._warm = (False, False)
    planner._plan = _kinds_plan(0, drive_before=True)
    heater = [1, 0]
    x = Estimate(50.0, q, ("rigid", "rigid"))
    assert planner._keep_warm(x, q, heater, (True, False), True) == (True, False)
    assert heater == [0, 0]


@pytest.mark.parametrize(("joint", "hybrid", "expected"), [
    (False, None, (0,)),  # one bend after the other: segment 0 bends alone now
    (False, 0, (0,)),     # segment 0's single bend of a hybrid plan (to the difference)
    (True, None, ()),     # a Case-3 bend of both: wait for segment 1 to melt
    (False, 1, ()),       # segment 1 bends the difference first: wait for it
])
def test_a_molten_segment_waits_for_the_other_when_the_plan_bends_them_together(
        robot, joint, hybrid, expected):
    """On a true robot that heats faster than its model (sampled robot 0 of the variation
    table, paper-4), segment 0 was molten and done with its hybrid single bend while segment
    1 still heated; bending segment 0 on to its target alone left segment 1 a bend that needs
    segment 0 solid again: 364 s against the oracle's 274 s. The bend now waits."""
    from twosr_mpc.controllers.mpc.schedule import Cycle, Schedule
    from twosr_mpc.loop.interfaces import Estimate

    cycle = Cycle(heat_on_s=0.0, bend_at_s=100.0, bend_s=2.0, heat_off_s=102.0)
    planner = MPCPlanner(robot)
    planner.reset(_short_task(robot))
    planner._plan = Schedule(((cycle,), (cycle,)), ((False,), (False,)), 190.0, 0.0, 190.0,
                             190.0, "optimal", joint=joint, hybrid=hybrid)
    x = Estimate(50.0, np.zeros(5), ("soft", "rigid"))
    assert planner._bending(x, (True, True)) == expected
    # the other segment done: nothing to wait for
    assert planner._bending(x, (True, False)) == (0,)
