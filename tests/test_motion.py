"""The continuous-motion NLP layer (twosr_mpc.controllers.mpc.motion) in closed loop with the
kinematics.

Times are simulated seconds (never wall time); the iteration counts come from ipopt's stats.
"""

from __future__ import annotations

import numpy as np
import pytest

from twosr_mpc import InputError
from twosr_mpc.config.tasks import task_error, wrap_angle
from twosr_mpc.controllers.mpc.motion import MotionOptions, MotionPlan, MotionPlanner
from twosr_mpc.controllers.mpc.nlp import FEASIBILITY_TOL, call_solver
from twosr_mpc.model.kinematics import MODELS, get_kinematics
from twosr_mpc.model.modes import RIGID, curvature_limit
from twosr_mpc.model.wheels import configuration_matrix

#: Closed-loop period of the simulated plant (s).
DT_S = 0.02
#: Gain of the proportional controller the planner must beat (1/s).
P_GAIN_PER_S = 2.0
#: Simulated time any of these short motions may take (s).
MAX_SIM_S = 4.0
#: Simulated time the loop keeps running after reaching, to check that it stays (s).
HOLD_S = 0.2
#: Simulated time of the runs towards a goal beyond the curvature limit (about twice what the
#: slowest of them, Case 3 in the exact model, takes to reach the limit) (s).
LIMIT_SIM_S = 1.5
#: Relative slack on the wheel-speed limit (floating point only: the NLP keeps a 5 % margin).
WHEEL_SLACK = 1e-9
#: How far (1/m) a curvature may pass its limit: ipopt's bound relaxation, ~FEASIBILITY_TOL.
CURVATURE_SLACK_PER_M = 10 * FEASIBILITY_TOL
#: "Stops at the limit": final curvature within this of the limit (1/m).
AT_LIMIT_PER_M = 1e-3
#: Test options: ipopt's CPU-time limit raised so that a loaded machine cannot make a solve fail
#: (solve times are measured by benchmarks/motion_nlp.py, never here), the loop's period as shift.
OPTIONS = MotionOptions(max_cpu_s=5.0, shift_s=DT_S)

START = np.array([0.0, 0.0, 0.0, 10.0, -5.0])


def wheel_peak(q: np.ndarray, sigma: tuple[int, int], v: np.ndarray, robot) -> float:
    return float(np.max(np.abs(configuration_matrix(q, sigma, robot) @ v)))


def assert_plan_within_limits(plan: MotionPlan, q: np.ndarray, sigma: tuple[int, int],
                              columns: tuple[int, ...], robot) -> None:
    w_max = robot.motors.max_wheel_speed_rad_s
    assert plan.status in ("solved", "shifted", "fallback")
    for arr in (plan.v, plan.v_sequence, plan.q_sequence):
        assert np.all(np.isfinite(arr))
    assert np.isfinite(plan.cost) and np.isfinite(plan.solve_time_s)
    n = plan.v_sequence.shape[0]
    assert plan.v_sequence.shape == (n, 5) and plan.q_sequence.shape == (n + 1, 5)
    np.testing.assert_array_equal(plan.v, plan.v_sequence[0])
    np.testing.assert_array_equal(plan.q_sequence[0], q)
    others = [j for j in range(5) if j not in columns]
    assert np.all(plan.v_sequence[:, others] == 0.0)  # exactly
    assert wheel_peak(q, sigma, plan.v, robot) <= w_max * (1 + WHEEL_SLACK)
    for qk, vk in zip(plan.q_sequence[:-1], plan.v_sequence, strict=True):
        assert wheel_peak(qk, sigma, vk, robot) <= w_max * (1 + WHEEL_SLACK)


def closed_loop(policy, q0: np.ndarray, goal: np.ndarray, sigma: tuple[int, int], robot,
                model: str = "exact", until_reached: bool = True,
                duration_s: float = MAX_SIM_S):
    """Apply policy(q) -> v every DT_S with the model's RK4 step; return (t_reached, qs)."""
    kin = get_kinematics(robot, model)
    q, t, reached, qs = q0.copy(), 0.0, None, [q0.copy()]
    while t < duration_s - 1e-9:
        if reached is None and task_error(q, goal).within(robot.tolerances):
            reached = t
            if until_reached:
                break
        if reached is not None and t >= reached + HOLD_S - 1e-9:
            break
        q = np.asarray(kin.step(q, sigma, policy(q), DT_S)).ravel()
        t += DT_S
        qs.append(q.copy())
    return reached, np.asarray(qs)


def proportional(robot, goal: np.ndarray, model: str = "exact"):
    """v = (W J)^+ W k e over the rigid columns, scaled to the wheel-speed limit."""
    kin = get_kinematics(robot, model)
    w = np.asarray(robot.weights)

    def policy(q: np.ndarray) -> np.ndarray:
        e = goal - q
        e[2] = wrap_angle(e[2])
        jac = np.asarray(kin.J(q, RIGID))[:, 2:]
        v = np.zeros(5)
        v[2:] = np.linalg.lstsq(w[:, None] * jac, w * P_GAIN_PER_S * e, rcond=None)[0]
        peak = wheel_peak(q, RIGID, v, robot)
        limit = robot.motors.max_wheel_speed_rad_s
        return v * (limit / peak) if peak > limit else v

    return policy


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.closed_loop
def test_rigid_drive_reaches_goal_faster_than_proportional(robot, model):
    goal = START + np.array([0.03, 0.0, 0.3, 0.0, 0.0])
    planner = MotionPlanner(robot, model, OPTIONS)
    plans = []

    def mpc(q: np.ndarray) -> np.ndarray:
        plan = planner.plan(q, goal, (2, 3, 4), RIGID)
        assert_plan_within_limits(plan, q, RIGID, (2, 3, 4), robot)
        plans.append(plan.status)
        return plan.v

    t_mpc, qs = closed_loop(mpc, START, goal, RIGID, robot, model, until_reached=False)
    t_p, _ = closed_loop(proportional(robot, goal, model), START, goal, RIGID, robot, model)
    assert t_mpc is not None and t_p is not None
    assert t_mpc < t_p, (t_mpc, t_p)
    assert task_error(qs[-1], goal).within(robot.tolerances)  # and it stays there
    assert set(plans) == {"solved"}
    np.testing.assert_array_equal(qs[:, 3:], np.tile(START[3:], (len(qs), 1)))  # shape locked


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize(("sigma", "column", "segment"), [((1, 0), 0, 0), ((0, 1), 1, 1)])
@pytest.mark.closed_loop
def test_case1_bend_reaches_curvature_with_body_fixed(robot, model, sigma, column, segment):
    goal = START.copy()
    goal[3 + segment] += 25.0
    planner = MotionPlanner(robot, model, OPTIONS)

    def mpc(q: np.ndarray) -> np.ndarray:
        plan = planner.plan(q, goal, (column,), sigma)
        assert_plan_within_limits(plan, q, sigma, (column,), robot)
        assert plan.status == "solved"
        return plan.v

    t, qs = closed_loop(mpc, START, goal, sigma, robot, model)
    assert t is not None
    assert abs(qs[-1, 3 + segment] - goal[3 + segment]) <= robot.tolerances.curvature_per_m
    # Case 1: the body frame and the other segment do not move at all
    np.testing.assert_array_equal(qs[:, :3], np.tile(START[:3], (len(qs), 1)))
    np.testing.assert_array_equal(qs[:, 4 - segment], START[4 - segment])


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize(("sigma", "columns", "start", "goal"), [
    ((1, 0), (0,), [0.0, 0.0, 0.0, 140.0, 0.0], [0.0, 0.0, 0.0, 200.0, 0.0]),
    ((1, 1), (0, 1), [0.0, 0.0, 0.0, 72.0, 72.0], [0.0, 0.0, 0.0, 100.0, 100.0]),
])
@pytest.mark.closed_loop
def test_goal_beyond_curvature_limit_stops_at_limit(robot, model, sigma, columns, start, goal):
    limit = curvature_limit(sigma, robot.geometry)
    planner = MotionPlanner(robot, model, OPTIONS)
    q0, qg = np.asarray(start), np.asarray(goal)
    statuses = []

    def mpc(q: np.ndarray) -> np.ndarray:
        plan = planner.plan(q, qg, columns, sigma)
        assert_plan_within_limits(plan, q, sigma, columns, robot)
        assert np.max(np.abs(plan.q_sequence[:, 3:])) <= limit + CURVATURE_SLACK_PER_M
        statuses.append(plan.status)
        return plan.v

    t, qs = closed_loop(mpc, q0, qg, sigma, robot, model, duration_s=LIMIT_SIM_S)
    assert t is None  # the goal is out of reach
    assert np.max(np.abs(qs[:, 3:])) <= limit + CURVATURE_SLACK_PER_M
    assert abs(qs[-1, 3] - limit) <= AT_LIMIT_PER_M
    assert set(statuses) == {"solved"}


@pytest.mark.closed_loop
def test_reach_cost_enters_the_tolerances_no_later_than_the_norm(robot):
    """The "reach" cost aims into a ball around the goal rather than at it: it does not brake
    for the goal, so it enters the tolerances no later."""
    goal = START + np.array([0.03, -0.01, 0.4, 0.0, 0.0])
    times = {}
    for cost in ("norm", "reach"):
        options = MotionOptions(max_cpu_s=5.0, shift_s=DT_S, step_s=DT_S, horizon=30,
                                stage_cost=cost, accel_limit=True)
        planner = MotionPlanner(robot, options=options)
        times[cost], _ = closed_loop(
            lambda q, p=planner: p.plan(q, goal, (2, 3, 4), RIGID, goal_radius=0.8).v,
            START, goal, RIGID, robot)
        assert times[cost] is not None
    assert times["reach"] <= times["norm"]
    with pytest.raises(InputError, match="goal_radius"):
        planner.plan(START, goal, (2, 3, 4), RIGID, goal_radius=-1.0)


@pytest.mark.closed_loop
def test_start_beyond_limit_does_not_go_further(robot):
    """Case 3 (limit pi / l) entered with a curvature above it: no further out, still solved."""
    sigma = (1, 1)
    limit = curvature_limit(sigma, robot.geometry)
    q0 = np.array([0.0, 0.0, 0.0, limit + 10.0, 20.0])
    planner = MotionPlanner(robot, options=OPTIONS)
    plan = planner.plan(q0, q0 + [0, 0, 0, 30.0, 30.0], (0, 1), sigma)
    assert plan.status == "solved"
    assert np.all(np.abs(plan.q_sequence[:, 3]) <= q0[3] + CURVATURE_SLACK_PER_M)
    back = planner.plan(q0, q0 - [0, 0, 0, 30.0, 0.0], (0, 1), sigma)
    assert back.status == "solved" and back.q_sequence[-1, 3] < q0[3] - 1.0


@pytest.mark.parametrize(("sigma", "columns", "delta"), [
    (RIGID, (2, 3, 4), [0.03, 0.01, 0.3, 0.0, 0.0]),
    ((1, 0), (0, 1), [0.0, 0.0, 0.0, 30.0, 0.0]),
])
@pytest.mark.closed_loop
def test_warm_start_needs_fewer_iterations(robot, sigma, columns, delta):
    goal = START + np.asarray(delta)
    kin = get_kinematics(robot)
    warm_planner = MotionPlanner(robot, options=OPTIONS)
    cold_planner = MotionPlanner(robot, options=OPTIONS)
    q = START.copy()
    warm_its, cold_its = [], []
    for i in range(10):
        plan = warm_planner.plan(q, goal, columns, sigma)
        assert plan.status == "solved"
        assert warm_planner.last_stats["warm"] == (i > 0)
        if i > 0:
            warm_its.append(warm_planner.last_stats["iter_count"])
            cold_planner.reset()
            cold = cold_planner.plan(q, goal, columns, sigma)
            assert cold.status == "solved" and not cold_planner.last_stats["warm"]
            cold_its.append(cold_planner.last_stats["iter_count"])
            # the same optimum either way
            assert abs(cold.cost - plan.cost) <= 1e-3 * max(1.0, plan.cost)
        q = np.asarray(kin.step(q, sigma, plan.v, DT_S)).ravel()
    assert sum(warm_its) < sum(cold_its), (warm_its, cold_its)
    assert max(warm_its) <= max(cold_its)


class Switchable:
    """A solver wrapper that can be told to fail in several ways."""

    def __init__(self) -> None:
        self.mode = "ok"
        self.calls = 0

    def __call__(self, solver, args):
        self.calls += 1
        if self.mode == "raise":
            raise RuntimeError("injected solver failure")
        sol = call_solver(solver, args)
        if self.mode == "nan":
            return {**sol, "x": sol["x"] * np.nan}
        if self.mode == "infeasible":  # looks fine, but breaks the dynamics
            return {**sol, "x": sol["x"] * 3.0 + 1.0}
        return sol


@pytest.mark.parametrize("failure", ["raise", "nan", "infeasible"])
def test_forced_failure_shifts_then_falls_back(robot, failure):
    opts = MotionOptions(max_cpu_s=5.0, horizon=6)  # shift_s None: one NLP step per call
    wrapper = Switchable()
    planner = MotionPlanner(robot, options=opts, solver_wrapper=wrapper)
    goal = START + np.array([0.03, 0.0, 0.3, 0.0, 0.0])
    cols = (2, 3, 4)
    kin = get_kinematics(robot)
    first = planner.plan(START, goal, cols, RIGID)
    assert first.status == "solved" and planner.last_stats["rejected"] is None
    wrapper.mode = failure
    q = np.asarray(kin.step(START, RIGID, first.v, opts.step_s)).ravel()
    statuses = []
    for _ in range(opts.horizon + 2):
        plan = planner.plan(q, goal, cols, RIGID)
        assert_plan_within_limits(plan, q, RIGID, cols, robot)
        assert planner.last_stats["rejected"]
        statuses.append(plan.status)
        q = np.asarray(kin.step(q, RIGID, plan.v, opts.step_s)).ravel()
    # the previous plan shifted while it lasts (horizon - 1 shifts), then the fall-back
    assert statuses == ["shifted"] * (opts.horizon - 1) + ["fallback"] * 3
    assert wrapper.calls == opts.horizon + 3  # a solve was tried every time
    # the first shifted plan is the solved plan one step on
    planner.reset()
    wrapper.mode = "ok"
    solved = planner.plan(START, goal, cols, RIGID)
    wrapper.mode = failure
    shifted = planner.plan(solved.q_sequence[1], goal, cols, RIGID)
    assert shifted.status == "shifted"
    np.testing.assert_allclose(shifted.v_sequence[:-1], solved.v_sequence[1:], atol=1e-12)
    np.testing.assert_allclose(shifted.q_sequence, solved.q_sequence[1:].tolist()
                               + [shifted.q_sequence[-1]], atol=1e-6)
    # no previous plan: straight to the fall-back, which still heads for the goal
    planner.reset()
    fb = planner.plan(START, goal, cols, RIGID)
    assert fb.status == "fallback"
    assert_plan_within_limits(fb, START, RIGID, cols, robot)
    err = [np.linalg.norm(np.asarray(robot.weights) * (goal - qk)) for qk in fb.q_sequence]
    assert np.all(np.diff(err) < 0.0)


def test_iteration_limit_is_a_failure(robot):
    planner = MotionPlanner(robot, options=MotionOptions(max_iter=1, max_cpu_s=5.0))
    sigma, cols = (1, 0), (0,)
    goal = START + np.array([0.0, 0.0, 0.0, 30.0, 0.0])
    plan = planner.plan(START, goal, cols, sigma)
    assert plan.status == "fallback"
    assert "Maximum_Iterations_Exceeded" in planner.last_stats["rejected"]
    assert_plan_within_limits(plan, START, sigma, cols, robot)
    assert plan.v[0] > 0.0  # bends towards the goal
    np.testing.assert_array_equal(plan.q_sequence[:, :3],
                                  np.tile(START[:3], (plan.q_sequence.shape[0], 1)))


@pytest.mark.closed_loop
def test_each_nlp_is_built_once(robot):
    planner = MotionPlanner(robot, options=OPTIONS)
    goal = START + np.array([0.01, 0.0, 0.1, 5.0, 5.0])
    calls = [((2, 3, 4), RIGID), ((4, 2, 3), RIGID), ([0], (1, 0)), ((0, 1), (1, 0)),
             ((1,), (0, 1)), ((0, 1), (1, 1))]
    for _ in range(3):
        for columns, sigma in calls:
            assert planner.plan(START, goal, columns, sigma).status == "solved"
    assert planner.build_count == 5
    assert set(planner.built) == {(RIGID, (2, 3, 4)), ((1, 0), (0,)), ((1, 0), (0, 1)),
                                  ((0, 1), (1,)), ((1, 1), (0, 1))}
    planner.reset()  # forgets warm starts, keeps the NLPs
    planner.plan(START, goal, (2, 3, 4), RIGID)
    planner.prepare((2, 3, 4), RIGID)
    assert planner.build_count == 5


@pytest.mark.parametrize(("columns", "sigma"), [
    ((0, 1), RIGID), ((2,), (1, 0)), ((), (0, 1)), ((5,), RIGID), (("a",), RIGID),
])
def test_bad_columns_are_refused(robot, columns, sigma):
    with pytest.raises(InputError, match="columns"):
        MotionPlanner(robot, options=OPTIONS).plan(START, START, columns, sigma)


def test_bad_inputs_and_options_are_refused(robot):
    planner = MotionPlanner(robot, options=OPTIONS)
    with pytest.raises(InputError, match="q must be finite"):
        planner.plan([0, 0, np.nan, 0, 0], START, (2, 3, 4), RIGID)
    with pytest.raises(InputError, match="q_goal must be 5 numbers"):
        planner.plan(START, START[:4], (2, 3, 4), RIGID)
    with pytest.raises(InputError, match="sigma must be two values"):
        planner.plan(START, START, (2, 3, 4), (0, 2))
    with pytest.raises(InputError, match="unknown model 'spiral'"):
        MotionPlanner(robot, "spiral")
    for bad in ({"horizon": 0}, {"step_s": 0.0}, {"speed_margin": 1.5}, {"input_weight": -1.0},
                {"hessian": "bfgs"}, {"shift_s": np.inf}, {"max_iter": 2.5},
                {"ipopt_options": 3}):
        with pytest.raises(InputError, match=f"motion option {next(iter(bad))}"):
            MotionOptions(**bad)


def test_extra_ipopt_options_reach_the_solver(robot):
    opts = MotionOptions(max_cpu_s=5.0, ipopt_options={"max_iter": 1})
    assert opts.ipopt_options == (("max_iter", 1),) and hash(opts)
    planner = MotionPlanner(robot, options=opts)
    plan = planner.plan(START, START + [0.03, 0, 0.3, 0, 0], (2, 3, 4), RIGID)
    assert plan.status == "fallback" and planner.last_stats["iter_count"] == 1


def test_plan_arrays_are_read_only(robot):
    plan = MotionPlanner(robot, options=OPTIONS).plan(START, START + [0.01, 0, 0, 0, 0],
                                                      (2, 3, 4), RIGID)
    with pytest.raises(ValueError, match="read-only"):
        plan.v[0] = 1.0


@pytest.mark.parametrize(("sigma", "columns", "delta"), [
    (RIGID, (2, 3, 4), [0.03, 0.0, 0.3, 0.0, 0.0]),
    ((1, 0), (0,), [0.0, 0.0, 0.0, 30.0, 0.0]),
    ((1, 1), (0, 1), [0.0, 0.0, 0.0, 5.0, 5.0]),
])
def test_a_step_toward_the_goal_is_the_fallback_plans_first_input_without_a_solve(
        robot, sigma, columns, delta):
    """``step_toward`` (a control step's interim input while its first plan is solved) is the
    fall-back plan's first input, and calls no solver."""
    calls = []
    planner = MotionPlanner(robot, options=OPTIONS,
                            solver_wrapper=lambda s, a: calls.append(s) or call_solver(s, a))
    goal = START + np.asarray(delta)
    v = planner.step_toward(START, goal, columns, sigma)
    assert calls == []
    others = [j for j in range(5) if j not in columns]
    assert np.all(np.isfinite(v)) and np.all(v[others] == 0.0) and v[list(columns)].any()
    assert wheel_peak(START, sigma, v, robot) <= (
        OPTIONS.speed_margin * robot.motors.max_wheel_speed_rad_s * (1 + WHEEL_SLACK))
    wrapper = Switchable()
    wrapper.mode = "raise"
    failing = MotionPlanner(robot, options=OPTIONS, solver_wrapper=wrapper)
    fallback = failing.plan(START, goal, columns, sigma)
    assert fallback.status == "fallback"
    np.testing.assert_allclose(v, fallback.v, rtol=0, atol=1e-12)
    with pytest.raises(InputError, match="q_goal"):
        planner.step_toward(START, [np.nan] * 5, columns, sigma)
