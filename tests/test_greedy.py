"""The greedy baselines: Algorithm 1 (``greedy``) and its weighted variant (``greedy-weighted``),
through the ideal kinematic plant."""

from __future__ import annotations

import numpy as np
import pytest

from twosr_mpc import InputError
from twosr_mpc.config.suites import default_suites
from twosr_mpc.config.tasks import Task
from twosr_mpc.controllers import (
    GreedyOptions,
    GreedyPlanner,
    WeightedGreedyOptions,
    WeightedGreedyPlanner,
    make_planner,
)
from twosr_mpc.loop.interfaces import Estimate
from twosr_mpc.loop.simulator import run
from twosr_mpc.model.kinematics import MODELS, get_kinematics
from twosr_mpc.model.modes import MODES, RIGID, input_columns
from twosr_mpc.plants.ideal import IdealPlant
from twosr_mpc.simulate import solve

RIGID_STATE = ("rigid", "rigid")
PAPER_TASKS = [t.name for t in default_suites(__import__("twosr_mpc").load_robot())[0].tasks]
#: The simulated time any paper task may take with instant stiffness changes (they take 1-7 s).
MAX_TASK_TIME_S = 60.0
#: Agreement of the planner's step with the pseudo-inverse computed independently (m/s, 1/(m s)).
STEP_TOL = 1e-9

R, VSS1, VSS2, BOTH = [0, 0], [1, 0], [0, 1], [1, 1]
#: The mode sequences of the authors' simulation code (Louashka/2sr-agent-simulation, commit
#: d75294b, run on the paper's five tasks, counted from the rigid start to the final lock).
AUTHORS_SEQUENCES = {
    "paper-1": [R, VSS2, R],
    "paper-2": [R, VSS1, R],
    "paper-3": [R, BOTH, VSS2, VSS1, R],
    "paper-4": [R, BOTH, VSS2, VSS1, R],
    "paper-5": [R, VSS2, VSS1, R],
}
#: The weighted variant's sequences on the two tasks where it departs from the authors' (it
#: trades shape against position and cycles rigid <-> both).
WEIGHTED_SEQUENCES = {
    "paper-3": [R, BOTH, R, BOTH, R, VSS1, VSS2, R],
    "paper-4": [R, BOTH, R, BOTH, R, VSS1, R],
}


@pytest.mark.parametrize("name", PAPER_TASKS)
@pytest.mark.closed_loop
def test_algorithm_1_reproduces_the_authors_mode_sequences(robot, name):
    """The paper's model, instant stiffness: the authors' code's sequences, exactly."""
    task = default_suites(robot)[0].get(name)
    res = solve(task, robot, "greedy", "paper", max_time_s=MAX_TASK_TIME_S, plant="ideal")
    assert res.success, res.status
    assert res.mode_sequence == AUTHORS_SEQUENCES[name]


@pytest.mark.parametrize("still_distance", [1e-15, 1e-9, 1e-6])
@pytest.mark.closed_loop
def test_the_sequences_hold_over_nine_decades_of_the_line_12_threshold(robot, still_distance):
    """Line 12's "> 0" needs a threshold in floating point; over nine decades of it the
    sequence of the task with most changes stays the authors'."""
    task = default_suites(robot)[0].get("paper-3")
    plant = IdealPlant(robot, "paper")
    planner = GreedyPlanner(robot, "paper", GreedyOptions(still_distance=still_distance))
    res = run(planner, task, plant, MAX_TASK_TIME_S)
    assert res.success and res.mode_sequence == AUTHORS_SEQUENCES["paper-3"]


@pytest.mark.parametrize("name", sorted(WEIGHTED_SEQUENCES))
@pytest.mark.closed_loop
def test_the_weighted_variant_keeps_its_own_sequences(robot, name):
    task = default_suites(robot)[0].get(name)
    res = solve(task, robot, "greedy-weighted", "paper", max_time_s=MAX_TASK_TIME_S,
                plant="ideal")
    assert res.success and res.planner == "greedy-weighted"
    assert res.mode_sequence == WEIGHTED_SEQUENCES[name]


@pytest.mark.parametrize("planner", ["greedy", "greedy-weighted"])
@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("name", PAPER_TASKS)
@pytest.mark.closed_loop
def test_greedy_reaches_each_paper_task(robot, planner, model, name):
    task = default_suites(robot)[0].get(name)
    res = solve(task, robot, planner, model, max_time_s=MAX_TASK_TIME_S, plant="ideal")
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


@pytest.mark.parametrize("planner", ["greedy", "greedy-weighted"])
@pytest.mark.closed_loop
def test_rigid_only_task_needs_no_switch(robot, planner):
    task = Task.from_arrays("drive", [0, 0, 0, 10, -5], [0.03, -0.02, 0.4, 10, -5], robot)
    res = solve(task, robot, planner, plant="ideal")
    assert res.success
    assert res.stiffness_switches == 0
    assert res.mode_sequence == [[0, 0]]


@pytest.mark.closed_loop
def test_already_at_target_takes_no_time(robot):
    task = Task.from_arrays("here", [0, 0, 0, 0, 0], [0.001, 0, 0, 0.5, 0], robot)
    res = solve(task, robot, "greedy", plant="ideal")
    assert res.success and res.task_time_s == 0.0 and res.compute_s.size == 0


@pytest.mark.parametrize(("planner_cls", "options_cls"), [
    (GreedyPlanner, GreedyOptions), (WeightedGreedyPlanner, WeightedGreedyOptions)],
    ids=["greedy", "greedy-weighted"])
@pytest.mark.closed_loop
def test_iteration_cap_ends_the_task(robot, planner_cls, options_cls):
    task = Task.from_arrays("far", [0, 0, 0, 0, 0], [0.5, 0, 0, 30, 30], robot)
    planner = planner_cls(robot, options=options_cls(max_iterations=5))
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


def test_weighted_variant_keeps_previous_mode_while_it_progresses(robot):
    """The weighted variant's rule: a mode that still reduces the weighted error at the set rate
    is not abandoned for a better one."""
    # weighted errors: position 8 mm / 2 mm = 4, curvature 6 / 1 = 6: bending VSS1 promises more,
    # but driving rigidly (the mode the task starts in) still makes good progress
    task = Task.from_arrays("t", [0, 0, 0, 0, 0], [0.008, 0.0, 0.0, 6.0, 0.0], robot)
    q = np.zeros(5)
    options = WeightedGreedyOptions(gain_per_s=2.0, min_progress_per_s=0.2)
    sticky = WeightedGreedyPlanner(robot, options=options)
    sticky.reset(task)
    assert sticky.candidate(q, (1, 0))[1] < sticky.candidate(q, RIGID)[1]
    assert sticky.make_step(Estimate(0.0, q, RIGID_STATE)).sigma == RIGID
    eager = WeightedGreedyPlanner(
        robot, options=WeightedGreedyOptions(gain_per_s=2.0, min_progress_per_s=100.0))
    eager.reset(task)
    assert eager.make_step(Estimate(0.0, q, RIGID_STATE)).sigma == (1, 0)


def test_algorithm_1_keeps_the_mode_while_it_moves(robot):
    """Lines 11-13: the robot starts rigid and rigid still moves it, so the planner stays rigid
    although bending VSS1 would bring it closer; once rigid no longer moves it, it switches."""
    task = Task.from_arrays("t", [0, 0, 0, 0, 0], [0.008, 0.0, 0.0, 6.0, 0.0], robot)
    planner = GreedyPlanner(robot)
    planner.reset(task)
    q = np.zeros(5)
    dist = {m: planner.distance(planner.propose(q, m).q_next) for m in MODES}
    assert min(dist, key=dist.get) == (1, 0) and dist[(1, 0)] < dist[RIGID]
    u = planner.make_step(Estimate(0.0, q, RIGID_STATE))
    assert u.sigma == RIGID and np.linalg.norm(u.v) > 0
    # at the target's pose rigid cannot move the robot: the closest mode wins
    at_pose = np.array([0.008, 0.0, 0.0, 0.0, 0.0])
    assert not planner.moves(at_pose, planner.propose(at_pose, RIGID))
    assert planner.make_step(Estimate(0.0, at_pose, RIGID_STATE)).sigma == (1, 0)


def test_algorithm_1_chooses_by_the_plain_distance(robot):
    """Line 9-10: the mode whose prediction is closest in the paper's plain distance (metres,
    radians and 1/m added raw), where the weighted variant chooses otherwise."""
    # 20 mm of position error (10 tolerances) against 3 1/m of curvature (3 tolerances): in the
    # plain distance the curvature dominates, in the weighted one the position
    task = Task.from_arrays("t", [0, 0, 0, 0, 0], [0.02, 0.0, 0.0, 3.0, 0.0], robot)
    q = np.zeros(5)
    plain, weighted = GreedyPlanner(robot), WeightedGreedyPlanner(robot)
    plain.reset(task)
    weighted.reset(task)
    distances = {m: plain.distance(plain.propose(q, m).q_next) for m in MODES}
    assert min(distances, key=distances.get) == (1, 0)
    weighted_errors = {m: weighted.candidate(q, m)[1] for m in MODES}
    assert min(weighted_errors, key=weighted_errors.get) == RIGID


@pytest.mark.parametrize("mode", MODES)
def test_algorithm_1_step_is_the_unweighted_pseudo_inverse(robot, mode):
    """Line 6: v = J^+ lambda e with the mode's unused input columns zero (as the authors'
    hybrid Jacobian has them), checked against numpy's pinv of that 5 x 5 matrix."""
    task = Task.from_arrays("t", [0.0, 0.0, 0.1, 5.0, -4.0], [0.001, 0.0005, 0.12, 5.2, -3.9],
                            robot)
    planner = GreedyPlanner(robot, options=GreedyOptions(gain_per_s=1.0))
    planner.reset(task)
    q = np.array(task.start)
    jac = np.asarray(get_kinematics(robot, "exact").J(q, mode))
    mask = np.zeros(5)
    mask[list(input_columns(mode))] = 1.0
    expected = np.linalg.pinv(jac * mask) @ (np.array(task.target) - q)
    proposal = planner.propose(q, mode)   # small error: no wheel reaches its limit
    np.testing.assert_allclose(proposal.v, expected, atol=STEP_TOL)
    np.testing.assert_allclose(proposal.q_next, q + jac @ expected * planner.step_s, atol=STEP_TOL)


def test_algorithm_1_stalls_when_the_chosen_mode_does_not_move(robot):
    task = Task.from_arrays("t", [0, 0, 0, 0, 0], [0.008, 0.0, 0.0, 6.0, 0.0], robot)
    planner = GreedyPlanner(robot, options=GreedyOptions(still_distance=1.0))
    planner.reset(task)
    u = planner.make_step(Estimate(0.0, np.zeros(5), RIGID_STATE))
    assert u.status == "stalled" and u.sigma == RIGID and not np.any(u.v)


@pytest.mark.parametrize("options", [GreedyOptions, WeightedGreedyOptions])
def test_options_are_validated(options):
    with pytest.raises(InputError, match="gain_per_s must be a finite number > 0"):
        options(gain_per_s=0.0)
    with pytest.raises(InputError, match="max_iterations must be >= 1"):
        options(max_iterations=0)
    with pytest.raises(InputError, match="step_s must be a finite number > 0"):
        options(step_s=-1.0)


def test_still_distance_is_validated():
    with pytest.raises(InputError, match="still_distance must be a finite number > 0"):
        GreedyOptions(still_distance=float("nan"))
    with pytest.raises(InputError, match="min_progress_per_s must be a finite number > 0"):
        WeightedGreedyOptions(min_progress_per_s=-1.0)


def test_make_planner_names_both_greedy_planners(robot):
    assert isinstance(make_planner("greedy", robot), GreedyPlanner)
    weighted = make_planner("greedy-weighted", robot)
    assert isinstance(weighted, WeightedGreedyPlanner) and weighted.name == "greedy-weighted"


def test_unknown_planner(robot):
    with pytest.raises(InputError, match="unknown planner 'astar'"):
        make_planner("astar", robot)


def test_make_step_before_reset(robot):
    with pytest.raises(RuntimeError, match="before reset"):
        GreedyPlanner(robot).make_step(Estimate(0.0, np.zeros(5), RIGID_STATE))


@pytest.mark.parametrize("planner", ["greedy", "greedy-weighted"])
@pytest.mark.closed_loop
def test_cli_solves_with_each_greedy_planner(cli, tmp_path, planner):
    import json

    out = tmp_path / "r.json"
    code, stdout, err = cli("solve", "--case", "paper-1", "--planner", planner, "--plant",
                            "ideal", "--model", "paper", "--json", str(out))
    assert code == 0, err
    assert f"[{planner} planner, paper model]" in stdout
    data = json.loads(out.read_text())
    assert data["planner"] == planner and data["mode_sequence"] == AUTHORS_SEQUENCES["paper-1"]


#: An estimate's covariance near the target, the shape rigid: the pose and the curvatures well
#: known (sigma 0.1 mm, 1 mrad, 0.02 1/m), and the estimator's resolution of a soft curvature.
KNOWN_COV = np.diag(np.square([1e-4, 1e-4, 1e-3, 0.02, 0.02]))
SOFT_RESOLUTION = 0.19


@pytest.mark.parametrize(("kappa_error", "melts"), [(0.3, False), (0.9, False), (1.3, True)])
def test_on_an_estimate_greedy_melts_a_rigid_segment_only_for_an_error_out_of_tolerance(
        robot, kappa_error, melts):
    """With the exact configuration Algorithm 1 chases every error, as the paper's does: its
    bends leave none, so it never melts a segment again for one within tolerance. On an
    estimate each bend leaves up to the noise: a rigid segment's curvature error confidently
    within tolerance (0.9 + 2 x 0.02 <= 1) is not worth a heating cycle (chasing such errors,
    greedy ran paper-3 to the time limit and paper-5 through a second cycle). Here VSS2 has
    just been bent to its target and 3 mm of position are left: Algorithm 1's plain distance
    prefers bending VSS1 to driving."""
    task = Task.from_arrays("t", [0, 0, 0, 0, 0], [0.003, 0.0, 0.0, kappa_error, 0.0], robot)
    before = np.array([0.003, 0.0, 0.0, 0.0, 3.0])  # VSS2 3 1/m past, the pose on target
    after = np.array([0.0, 0.0, 0.0, 0.0, 0.0])      # VSS2 on target, 3 mm to drive
    vss2_soft = ("rigid", "soft")
    for cov, expect in ((None, (1, 0)), (KNOWN_COV, (1, 0) if melts else RIGID)):
        planner = GreedyPlanner(robot)
        planner.reset(task)
        extra = {} if cov is None else {"q_covariance": cov,
                                        "soft_curvature_sigma": SOFT_RESOLUTION}
        assert planner.make_step(Estimate(0.0, before, RIGID_STATE, **extra)).sigma == (0, 1)
        u = planner.make_step(Estimate(1.0, after, vss2_soft, **extra))
        assert u.sigma == expect and u.info.get("phase") == "wait" and not np.any(u.v)
