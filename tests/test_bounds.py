"""The task-time lower bound (twosr_mpc.analysis.bounds): its size, its validity against the greedy
planner and against other heating histories, and its building blocks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twosr_mpc import InputError
from twosr_mpc.analysis import bounds
from twosr_mpc.config.params import CONTROL_PERIOD_S
from twosr_mpc.config.suites import default_suites, find_case
from twosr_mpc.config.tasks import Task
from twosr_mpc.model.case3 import case3_invariant
from twosr_mpc.model.collision import self_collision
from twosr_mpc.model.kinematics import jacobian_batch
from twosr_mpc.model.thermal_nodes import NodalFibreThermal
from twosr_mpc.model.wheels import configuration_matrix
from twosr_mpc.simulate import solve

#: The thermal bound of a short reshape on the prototype: melt (~100 s) plus solidify (~85 s).
RESHAPE_BOUND_RANGE_S = (180.0, 200.0)
#: What counts as a zero bound (s).
ZERO_BOUND_S = 1e-9
#: Relative slack of float comparisons of speeds and times.
REL_TOL = 1e-9
#: The LP over-estimates the exact (vertex) speed by at most its direction-grid inflation.
LP_INFLATION = 1.0 / math.cos(math.pi / bounds.N_DIRECTIONS)
#: Shapes (kappa1, kappa2) at which the speed limits are checked (1/m).
SHAPES = [(0.0, 0.0), (28.0, -16.0), (-38.0, -24.0), (60.0, 60.0), (-120.0, 30.0)]
#: Curvature changes (1/m) of the monotonicity check, from a straight fibre.
KAPPA_CHANGES = [0.5, 2.0, 10.0, 40.0, 75.0, 120.0, 150.0]
#: Random configurations of the curvature-rate check.
N_RANDOM_SHAPES = 2000

PAPER = default_suites(__import__("twosr_mpc").load_robot())[0]


def _task(robot, start, target, name="t"):
    return Task.from_arrays(name, start, target, robot)


@pytest.mark.closed_loop
def test_bound_for_a_reshaping_task_is_melt_plus_solidify(robot):
    task = PAPER.get("paper-1")  # VSS2: -16 -> 3 1/m
    b = bounds.task_time_lower_bound(task, robot)
    th = bounds.thermal_limits(robot)
    lo, hi = RESHAPE_BOUND_RANGE_S
    assert lo <= b.total_s <= hi
    assert b.binding == "thermal" and b.total_s == b.thermal_s
    seg = b.segments[1]
    assert seg.needs_reshape and not b.segments[0].needs_reshape
    assert seg.total_s == pytest.approx(seg.melt_s + seg.bend_s + seg.solidify_s)
    assert th.melt_s == pytest.approx(100.0, abs=0.1)  # the calibration
    assert seg.total_s == pytest.approx(th.melt_s + th.solidify_s, abs=1.0)
    # the least cooling is shorter than from the first melt, shorter than from 65 C
    assert th.solidify_s < th.solidify_after_first_melt_s < th.solidify_from_soft_setpoint_s
    assert th.peak_current_a <= th.max_current_a * (1 + REL_TOL)
    # the bound lies below what the simplest history (heat, then cut) reaches
    assert seg.total_s <= seg.single_switch_s
    assert b.explanation


@pytest.mark.closed_loop
def test_bound_is_zero_when_start_is_target(robot):
    q = [0.25, 0.25, 0.1, 20.0, -10.0]
    b = bounds.task_time_lower_bound(_task(robot, q, q), robot)
    assert 0.0 <= b.total_s <= ZERO_BOUND_S
    assert b.thermal_s == 0.0 and not any(s.needs_reshape for s in b.segments)


@pytest.mark.closed_loop
def test_within_tolerance_needs_nothing(robot):
    tol = robot.tolerances
    start = [0.25, 0.25, 0.1, 20.0, -10.0]
    target = [0.25 + 0.9 * tol.position_m, 0.25, 0.1 + 0.9 * tol.orientation_rad,
              20.0 + 0.9 * tol.curvature_per_m, -10.0]
    assert bounds.task_time_lower_bound(_task(robot, start, target), robot).total_s <= ZERO_BOUND_S


@pytest.mark.parametrize("planner", ["greedy", "greedy-weighted"])
@pytest.mark.parametrize("name", [t.name for t in PAPER.tasks])
@pytest.mark.closed_loop
def test_greedy_never_beats_the_bound(robot, greedy_paper, name, planner):
    """Both greedy baselines through the thermal plant (the session's cached runs)."""
    b = bounds.task_time_lower_bound(PAPER.get(name), robot)
    res = greedy_paper(name, planner)
    assert res.success, res.status
    assert res.task_time_s >= b.total_s
    assert b.binding == "thermal"  # every paper task reshapes a segment


@pytest.mark.closed_loop
def test_rigid_only_task_bound_below_greedy_and_straight_drive(robot):
    start = (0.25, 0.25, 0.0, 10.0, -5.0)
    # translation only: an ideal straight-line drive at the wheels' limit
    target = (0.28, 0.26, 0.0, 10.0, -5.0)
    b = bounds.task_time_lower_bound(_task(robot, start, target), robot)
    assert b.binding == "motion" and b.thermal_s == 0.0 and b.total_s > 0.0
    dp = np.subtract(target[:2], start[:2])
    d = dp / np.linalg.norm(dp)
    vmat = configuration_matrix([0, 0, 0, start[3], start[4]], (0, 0), robot)
    speed = robot.motors.max_wheel_speed_rad_s / float(np.max(np.abs(vmat[:, 2:4] @ d)))
    straight = (np.linalg.norm(dp) - robot.tolerances.position_m) / speed
    assert b.total_s <= straight * (1 + REL_TOL)
    res = solve(_task(robot, start, target), robot, "greedy")
    assert res.success and res.task_time_s >= b.total_s
    # with a turn as well
    turn = (0.27, 0.24, 0.4, 10.0, -5.0)
    b2 = bounds.task_time_lower_bound(_task(robot, start, turn), robot)
    res2 = solve(_task(robot, start, turn), robot, "greedy")
    assert res2.success and b2.total_s > 0.0 and res2.task_time_s >= b2.total_s
    assert b2.total_s < bounds.thermal_limits(robot).reshape_min_s


@pytest.mark.parametrize("shape", SHAPES)
def test_lp_speed_covers_pure_translation_and_matches_vertices(robot, shape):
    u_max, r_max = bounds.rigid_speed_limits(*shape, robot)
    w = robot.motors.max_wheel_speed_rad_s
    vmat = configuration_matrix([0, 0, 0, *shape], (0, 0), robot)[:, 2:5]
    # independent: a pure translation (or rotation) with the fastest wheel at its limit
    for theta in np.linspace(0.0, 2.0 * math.pi, 37):
        d = np.array([math.cos(theta), math.sin(theta), 0.0])
        assert u_max >= w / float(np.max(np.abs(vmat @ d))) * (1 - REL_TOL)
    assert r_max >= w / float(np.max(np.abs(vmat[:, 2]))) * (1 - REL_TOL)
    # exact maxima at the polytope's vertices
    verts = bounds.rigid_twist_vertices(vmat, w)
    exact_u = float(np.max(np.hypot(verts[:, 0], verts[:, 1])))
    assert exact_u * (1 - REL_TOL) <= u_max <= exact_u * LP_INFLATION * (1 + 1e-6)
    assert r_max == pytest.approx(float(np.max(np.abs(verts[:, 2]))), rel=1e-6)


def test_rigid_speed_is_unbounded_where_the_wheel_matrix_loses_rank(robot):
    # the four wheels' rolling lines meet in one point here (the LUs curl into each other)
    u_max, _ = bounds.rigid_speed_limits(-58.80756419925031, -40.14503491807728, robot)
    assert u_max > 1.0  # m/s: at least several times the straight fibre's ~0.14 m/s


@pytest.mark.parametrize("model", ["exact", "paper"])
@pytest.mark.closed_loop
def test_bound_grows_with_the_curvature_change(robot, model):
    start = (0.25, 0.25, 0.0, 0.0, 0.0)
    totals = [bounds.task_time_lower_bound(_task(robot, start, (0.25, 0.25, 0.0, dk, 0.0)),
                                           robot, model).total_s for dk in KAPPA_CHANGES]
    assert totals[0] <= ZERO_BOUND_S  # within tolerance
    assert all(b >= a for a, b in zip(totals[:-1], totals[1:], strict=True))
    assert totals[1] >= RESHAPE_BOUND_RANGE_S[0]


@pytest.mark.parametrize("model", ["exact", "paper"])
@pytest.mark.closed_loop
def test_curvature_rate_limit_covers_the_jacobian(robot, model):
    rng = np.random.default_rng(1)
    kmax = robot.geometry.kappa_max_per_m
    qs = np.zeros((N_RANDOM_SHAPES, 5))
    qs[:, :3] = rng.uniform(-1.0, 1.0, (N_RANDOM_SHAPES, 3))
    qs[:, 3:] = rng.uniform(-kmax, kmax, (N_RANDOM_SHAPES, 2))
    lu = robot.geometry.wheel_radius_m * robot.motors.max_wheel_speed_rad_s
    for j in (0, 1):
        limit = bounds.curvature_rate_limit(robot, j, model)
        for mode in ((1, 0), (0, 1), (1, 1)):
            jac = jacobian_batch(qs, mode, robot, model)
            rate = lu * (np.abs(jac[:, 3 + j, 0]) + np.abs(jac[:, 3 + j, 1]))
            assert float(np.max(rate)) <= limit * (1 + REL_TOL)


def test_bend_distance_counts_the_case3_clip(robot):
    lim = robot.geometry.kappa_max_both_per_m
    tol = robot.tolerances.curvature_per_m
    assert bounds.bend_distance(0.0, 30.0, robot, tol) == pytest.approx(30.0 - tol)
    assert bounds.bend_distance(150.0, 0.0, robot, tol) == pytest.approx(lim - tol)
    assert bounds.bend_distance(10.0, 10.5, robot, tol) == 0.0


def _coolest_coil_c(sim) -> float:
    if isinstance(sim, NodalFibreThermal):
        return float(np.min(sim.section_coil_temperature_c[0]))
    return float(sim.coil_temperature_c[0])


def _hottest_c(sim) -> float:
    if isinstance(sim, NodalFibreThermal):
        return float(max(np.max(sim.section_coil_temperature_c[0]),
                         np.max(sim.section_rod_temperature_c[0])))
    return float(max(sim.coil_temperature_c[0], sim.rod_temperature_c[0]))


def _completion(robot, policy, n_required, segments, horizon_s=400.0):
    """Run one segment under ``policy(step, sim) -> soft?``; the first solid sample (s) after
    ``n_required`` molten samples, and the lowest coil temperature at a molten sample."""
    th = robot.thermal
    soft, rigid = np.full(2, th.soft_setpoint_c), np.full(2, th.rigid_setpoint_c)
    sim, n, coil_min = bounds._segment_model(robot, segments), 0, math.inf
    for i in range(int(horizon_s / CONTROL_PERIOD_S)):
        state = sim.stiffness[0]
        if state == "soft":
            n += 1
            coil_min = min(coil_min, _coolest_coil_c(sim))
        elif state == "rigid" and n >= n_required:
            return i * CONTROL_PERIOD_S, coil_min
        sim.step(soft if (n < n_required and policy(i, sim)) else rigid, CONTROL_PERIOD_S)
    return math.inf, coil_min


@pytest.mark.parametrize("segments", bounds.SEGMENT_MODELS)
@pytest.mark.parametrize("soft_s", [0.0, 1.0, 10.0])
@pytest.mark.closed_loop
def test_no_heating_history_beats_the_thermal_bound(robot, soft_s, segments):
    """Histories other than heat-then-cut: hold the alloy just molten by toggling, PWM duties,
    a pause before heating. None completes before the bound; the coil is never colder than the
    liquidus while the alloy is molten (the bound's assumption)."""
    dt = CONTROL_PERIOD_S
    n = max(1, math.ceil(soft_s / dt - 1e-9))
    bound = bounds.reshape_time_lower_bound(robot, soft_s, segments)
    liquidus = robot.thermal.melting_point_c
    policies = [
        lambda i, s: True,                                       # heat, cut once molten enough
        lambda i, s: s.temperature_c[0] < liquidus + 0.05,       # toggled: just molten
        lambda i, s: s.temperature_c[0] < liquidus + 0.5,
        lambda i, s: (i % 50) < 40,                              # PWM 80 %, 1 s period
        lambda i, s: (i % 7) < 6,                                # PWM 86 %, fast
        lambda i, s: i * dt >= 5.0,                              # a 5 s pause first
    ]
    for policy in policies:
        done, coil_min = _completion(robot, policy, n, segments)
        assert done >= bound
        assert coil_min >= liquidus
    assert bounds.single_switch_time(robot, soft_s, segments) >= bound


#: Random set-point histories that the two assumptions of the two-segment bound are checked on.
N_HISTORIES = 6
#: Their length (s) and the step they are simulated at (the plant's own).
HISTORY_S = 420.0


def _history(robot, segments, switch_times, dt=CONTROL_PERIOD_S):
    """Toggle segment 0's set-point at ``switch_times`` (from soft); every remelt gap (from the
    last solid sample to the first molten one, after a previous melt) and the hottest coil or
    rod at a sample where the segment is solid."""
    th = robot.thermal
    sim = bounds._segment_model(robot, segments)
    soft = True
    last_rigid, melted, gaps, hottest = 0.0, False, [], -math.inf
    switches = sorted(switch_times)
    for i in range(int(HISTORY_S / dt)):
        t = i * dt
        while switches and switches[0] <= t:
            switches.pop(0)
            soft = not soft
        state = sim.stiffness[0]
        if state == "rigid":
            last_rigid = t
            hottest = max(hottest, _hottest_c(sim))
        elif state == "soft":
            if melted and last_rigid is not None:
                gaps.append(t - last_rigid)
            melted, last_rigid = True, None
        sp = th.soft_setpoint_c if soft else th.rigid_setpoint_c
        sim.step(np.full(2, sp), dt)
    return gaps, hottest


@pytest.mark.parametrize("segments", bounds.SEGMENT_MODELS)
@pytest.mark.closed_loop
def test_remelt_bound_and_the_coil_ceiling_hold_over_histories(robot, segments):
    """Assumption A2 (no coil or rod hotter than T_hi while the segment is solid) over random
    toggling histories and the fastest re-heating there is (heat, cut, heat again the moment the
    alloy is solid); and no remelt from a solid sample to a molten one faster than the remelt
    bound R."""
    remelt = bounds.remelt_time_lower_bound(robot, segments)
    ceiling = bounds.coil_ceiling_c(robot, segments)
    rng = np.random.default_rng(5)
    histories = [list(np.cumsum(rng.uniform(2.0, 120.0, 12))) for _ in range(N_HISTORIES)]
    gaps_all = []
    for switches in histories:
        gaps, hottest = _history(robot, segments, switches)
        assert hottest <= ceiling
        gaps_all += gaps
    # heat to molten, cut, and heat again as soon as it is solid: the quickest remelt
    th = robot.thermal
    sim = bounds._segment_model(robot, segments)
    soft, rigid = np.full(2, th.soft_setpoint_c), np.full(2, th.rigid_setpoint_c)
    dt = CONTROL_PERIOD_S
    for target, sp in (("soft", soft), ("rigid", rigid), ("soft", soft)):
        took = 0.0
        while sim.stiffness[0] != target:
            sim.step(sp, dt)
            took += dt
            if sim.stiffness[0] == "rigid":
                assert _hottest_c(sim) <= ceiling
        if target == "soft" and took < HISTORY_S and sim.time_s > took:  # the second melt
            gaps_all.append(took)  # from the solid sample it started at
    assert min(gaps_all) >= remelt - bounds.THERMAL_SLACK_S
    assert th.melting_point_c < ceiling < th.soft_setpoint_c + 5.0


#: The hybrid window is checked again on a grid this many times finer than the bound's (its
#: grid assumption: no free pocket narrower than the spacing).
FINE_GRID_FACTOR = 10
#: Tasks of the uniform suite whose single bend ends in self-collision whichever segment bends.
COLLIDING_HYBRIDS = ["uniform-028", "uniform-046", "uniform-048"]


@pytest.mark.parametrize("model", ["exact", "paper"])
def test_the_hybrid_window_is_where_the_case3_coordinate_is_within_twice_the_tolerance(
        robot, model):
    """At the window's ends, with the other segment at its start curvature, phi(kappa1) -
    phi(kappa2) is the target's plus or minus twice the curvature tolerance."""
    task = PAPER.get("paper-5")
    inv = case3_invariant(robot, model)
    tol = task.tol(robot).curvature_per_m
    s, t = task.start_q, task.target_q
    d_target = float(inv.phi(t[3]) - inv.phi(t[4]))
    for first in (0, 1):
        lo, hi = bounds.hybrid_window(task, robot, first, model)
        assert lo < hi
        gaps = []
        for end in (lo, hi):
            k = np.array(s[3:], dtype=float)
            k[first] = end
            gaps.append(float(inv.phi(k[0]) - inv.phi(k[1])) - d_target)
        assert sorted(gaps) == pytest.approx([-2.0 * tol, 2.0 * tol], abs=1e-6)
        assert bounds.hybrid_order_free(task, robot, first, model)
    with pytest.raises(InputError, match="first must be segment 0 or 1"):
        bounds.hybrid_window(task, robot, 2)


@pytest.mark.parametrize("name", COLLIDING_HYBRIDS)
def test_a_hybrid_that_ends_in_self_collision_both_ways_leaves_the_sequential_bound(
        robot, name):
    """Either segment bending the difference alone ends, anywhere in the window, in a shape
    whose LUs overlap (also on a grid ten times finer): the bound is that of one segment
    solidifying between the bends, melt + solidify + dt + solidify."""
    task = find_case(name, robot)
    for first in (0, 1):
        assert not bounds.hybrid_order_free(task, robot, first)
        lo, hi = bounds.hybrid_window(task, robot, first)
        n = FINE_GRID_FACTOR * math.ceil((hi - lo) / bounds.HYBRID_GRID_STEP_PER_M) + 1
        q = np.array(task.start_q, dtype=float)
        for kappa in np.linspace(lo, hi, n):
            q[3 + first] = kappa
            assert self_collision(q, robot) is not None
    tl = bounds.thermal_limits(robot)
    lb = bounds.task_time_lower_bound(task, robot)
    sequential = tl.melt_s + tl.solidify_s + CONTROL_PERIOD_S + tl.solidify_s
    assert lb.differential_s == pytest.approx(sequential - bounds.THERMAL_SLACK_S, rel=REL_TOL)
    assert lb.total_s == lb.differential_s
    assert lb.differential_s > lb.thermal_s + bounds.remelt_time_lower_bound(robot)
    assert "curling the body into itself" in lb.explanation


def test_differential_bound(robot):
    """paper-4 changes kappa1 by 23 and kappa2 by 19 1/m: the difference needs a bend of one
    segment alone, then a remelt of the other (or a solidification between), so its bound is
    melt + bend + remelt + solidify, above both segments' own. paper-3 changes both alike (a
    joint Case-3 bend may do it): no such term. The paper's model keeps phi(kappa1) -
    phi(kappa2) in Case 3 instead: paper-4's changes are alike in it, paper-5's are not."""
    tl = bounds.thermal_limits(robot)
    lb = bounds.task_time_lower_bound(PAPER.get("paper-4"), robot)
    remelt = bounds.remelt_time_lower_bound(robot)
    assert lb.differential_s > lb.thermal_s and lb.total_s == lb.differential_s
    assert lb.differential_s >= tl.melt_s + remelt + tl.solidify_s - bounds.THERMAL_SLACK_S
    assert lb.differential_s <= tl.melt_s + remelt + tl.solidify_s + 1.0  # a short bend
    assert bounds.task_time_lower_bound(PAPER.get("paper-3"), robot).differential_s == 0.0
    assert bounds.differential_time_lower_bound(PAPER.get("paper-4"), robot, "paper") == 0.0
    paper5 = bounds.task_time_lower_bound(PAPER.get("paper-5"), robot, "paper")
    assert paper5.total_s == paper5.differential_s > paper5.thermal_s
    assert bounds.differential_step_count(PAPER.get("paper-5"), robot, "paper") < (
        bounds.differential_step_count(PAPER.get("paper-5"), robot))  # its K grows with kappa
    lumped = bounds.task_time_lower_bound(PAPER.get("paper-4"), robot, segments="lumped")
    assert lumped.differential_s > 0.0
    with pytest.raises(InputError, match="segments must be one of"):
        bounds.thermal_limits(robot, "lump")


def test_bad_input(robot):
    task = PAPER.get("paper-1")
    with pytest.raises(InputError, match="unknown model 'spiral'"):
        bounds.task_time_lower_bound(task, robot, model="spiral")
    with pytest.raises(InputError, match="soft_s must be a finite number >= 0"):
        bounds.reshape_time_lower_bound(robot, -1.0)
    with pytest.raises(InputError, match="segment must be 0 or 1"):
        bounds.curvature_rate_limit(robot, 2)
