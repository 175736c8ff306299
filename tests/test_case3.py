"""What a Case-3 bend keeps: phi(kappa1) - phi(kappa2), against integrated Case-3 motions and an
independent quadrature of the paper's fit; and the MPC's Case-3 goals on the paper's model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from twosr_mpc.config.tasks import Task
from twosr_mpc.controllers import MPCPlanner
from twosr_mpc.model.case3 import case3_invariant
from twosr_mpc.model.kinematics import get_kinematics

#: A Case-3 motion integrated by RK4 (20 ms steps) keeps the coordinate difference to this (1/m):
#: the table's interpolation error and RK4's, far below the 1 1/m tolerance.
INVARIANT_TOL_PER_M = 1e-4
#: The tabulated phi against an adaptive quadrature of the fit (1/m).
QUADRATURE_TOL_PER_M = 1e-6
#: The paper's model drifts kappa1 - kappa2 by more than this in the motions below (1/m): the
#: invariance above is not the exact model's difference in disguise.
DIFFERENCE_DRIFT_PER_M = 2.0
#: Round trips phi -> inverse (1/m).
ROUND_TRIP_TOL_PER_M = 1e-9
#: The MPC's Case-3 goals against the path they lie on (1/m).
GOAL_TOL_PER_M = 1e-6


def _case3_motion(robot, model, q0, v_m_s, steps):
    kin = get_kinematics(robot, model)
    q = np.asarray(q0, dtype=float)
    v = np.array([v_m_s, v_m_s, 0.0, 0.0, 0.0])
    for _ in range(steps):
        q = kin.step(q, np.array([1, 1]), v, 0.02).full().ravel()
    return q


@pytest.mark.parametrize(("start", "v_m_s"), [
    ((20.0, 10.0), 0.01),    # both grow
    ((45.0, 10.0), -0.01),   # both shrink, one through zero (the smoothed |kappa l|)
    ((-50.0, 10.0), 0.01),   # opposite signs
])
def test_a_case3_motion_of_the_paper_model_keeps_the_coordinate_difference(robot, start, v_m_s):
    inv = case3_invariant(robot, "paper")
    q0 = np.array([0.0, 0.0, 0.0, *start])
    q = _case3_motion(robot, "paper", q0, v_m_s, 150)
    assert np.all(np.abs(q[3:]) < robot.geometry.kappa_max_both_per_m)
    before = inv.phi(q0[3]) - inv.phi(q0[4])
    after = inv.phi(q[3]) - inv.phi(q[4])
    assert abs(after - before) < INVARIANT_TOL_PER_M
    assert abs((q[3] - q[4]) - (q0[3] - q0[4])) > DIFFERENCE_DRIFT_PER_M


def test_the_exact_model_keeps_the_difference_itself(robot):
    inv = case3_invariant(robot, "exact")
    assert inv.identity
    q0 = np.array([0.0, 0.0, 0.0, 20.0, 10.0])
    q = _case3_motion(robot, "exact", q0, 0.01, 100)
    assert abs((q[3] - q[4]) - 10.0) < INVARIANT_TOL_PER_M
    assert inv.phi(12.5) == 12.5 and inv.inverse(-3.0) == -3.0
    assert inv.partner(4.0, -21.0, -1.0) == 4.0 - 21.0 + 1.0


def test_phi_matches_a_quadrature_of_the_fit(robot):
    """phi' = K_3(0) / K_3(kappa) = rho_3(kappa) / rho_3(0), from the fit's formula with the
    robot file's smoothing of |kappa l|, integrated by scipy's adaptive quadrature."""
    inv = case3_invariant(robot, "paper")
    sp, l_seg = robot.spiral, robot.geometry.segment_length_m
    c, eps = sp.b_abs[2] / sp.m[2], sp.abs_smoothing_rad

    def slope(kappa):
        a = kappa * l_seg
        return math.exp(-c * (math.sqrt(a * a + eps * eps) - eps))

    for kappa in (0.3, 5.0, 20.0, 60.0, robot.geometry.kappa_max_per_m):
        ref, _ = quad(slope, 0.0, kappa, points=[0.0], epsabs=1e-12, epsrel=1e-12)
        assert abs(inv.phi(kappa) - ref) < QUADRATURE_TOL_PER_M, kappa
        assert abs(inv.phi(-kappa) + ref) < QUADRATURE_TOL_PER_M, kappa


def test_phi_is_odd_increasing_contracting_and_inverted(robot):
    inv = case3_invariant(robot, "paper")
    top = 2.0 * robot.geometry.kappa_max_per_m  # beyond the table: its linear extension
    kappa = np.linspace(-top, top, 2001)
    phi = np.asarray(inv.phi(kappa))
    assert np.all(np.diff(phi) > 0.0)
    assert np.all(np.diff(phi) <= np.diff(kappa) + 1e-12)  # phi' <= 1
    np.testing.assert_allclose(phi, -np.asarray(inv.phi(-kappa)), atol=ROUND_TRIP_TOL_PER_M)
    np.testing.assert_allclose(inv.inverse(phi), kappa, atol=ROUND_TRIP_TOL_PER_M)
    assert isinstance(inv.phi(3.0), float) and isinstance(inv.inverse(3.0), float)


def test_centred_lies_on_the_path_with_equal_and_opposite_errors(robot):
    inv = case3_invariant(robot, "paper")
    kappa, target = np.array([20.0, 10.0]), np.array([50.0, 38.0])
    goal = inv.centred(kappa, target)
    assert abs((inv.phi(goal[0]) - inv.phi(goal[1])) - (inv.phi(20.0) - inv.phi(10.0))) < (
        GOAL_TOL_PER_M)
    assert abs((goal[0] - target[0]) + (goal[1] - target[1])) < GOAL_TOL_PER_M
    exact = case3_invariant(robot, "exact").centred(kappa, target)
    np.testing.assert_allclose(exact, [49.0, 39.0])  # errors -1 and +1


def _planner(robot, start, target):
    planner = MPCPlanner(robot, "paper")
    planner.reset(Task.from_arrays("case3", [0.25, 0.25, 0.0, *start], [0.25, 0.25, 0.0, *target],
                                   robot))
    return planner


def test_the_mpc_joint_bend_of_the_paper_model_follows_its_case3_path(robot):
    """Paper-3 and -4 with the paper's model took 724 and 520 s (greedy 377 and 350): the joint
    and hybrid plans assumed Case 3 keeps kappa1 - kappa2. A target that one Case-3 bend
    reaches, changing kappa1 - kappa2 by 1.8 1/m (twice the margin of a joint bend), had no
    joint bend."""
    q0 = np.array([0.0, 0.0, 0.0, 20.0, 10.0])
    end = _case3_motion(robot, "paper", q0, 0.01, 70)
    planner = _planner(robot, q0[3:], end[3:])
    q = np.array([0.25, 0.25, 0.0, 20.0, 10.0])
    goal = planner._joint_target(q)
    assert goal is not None
    np.testing.assert_allclose(goal[3:], end[3:], atol=1e-3)
    assert planner._joint_time_s(q) is not None
    planner._case3 = case3_invariant(robot, "exact")  # what the MPC assumed before
    assert planner._joint_target(q) is None


def test_the_mpc_hybrid_single_bend_of_the_paper_model_ends_on_the_path_to_the_target(robot):
    inv = case3_invariant(robot, "paper")
    start, target = (4.0, -3.0), (-21.0, 30.0)
    planner = _planner(robot, start, target)
    q = np.array([0.25, 0.25, 0.0, *start])
    mid = planner._hybrid_goal(q, 0)
    assert mid is not None and mid[4] == start[1]
    assert abs((inv.phi(mid[3]) - inv.phi(mid[4])) - (inv.phi(target[0]) - inv.phi(target[1]))) < (
        GOAL_TOL_PER_M)
    e = planner._errors(q)
    # the single bend's distance to that curvature, and the anchor held until it is bent
    assert abs(planner._difference_error(q, e, 0) - (mid[3] - q[3])) < GOAL_TOL_PER_M
    assert abs((mid[3] - q[3]) - (e[3] - e[4])) > DIFFERENCE_DRIFT_PER_M  # not the difference
