"""Decisions on an estimate: an error within the noise is not acted on, and within tolerance
only with the stated confidence; with the exact configuration both are the plain rules."""

from __future__ import annotations

import numpy as np
import pytest

from twosr_mpc.config.tasks import task_error
from twosr_mpc.controllers.confidence import (
    DECISION_Z,
    confidently_within,
    deadband,
    decision_sigma,
    q_sigma,
)

TARGET = np.array([0.1, 0.2, 0.3, 10.0, -5.0])
SIGMA = np.array([1e-4, 2e-4, 1e-3, 0.05, 0.1])


def test_an_error_within_the_noise_counts_as_zero():
    e = np.array([1.5e-4, 5e-4, -1.9e-3, 0.2, -0.21])
    out = deadband(e, SIGMA)
    inside = np.abs(e) <= DECISION_Z * SIGMA
    assert inside.tolist() == [True, False, True, False, False]
    assert np.array_equal(out[inside], np.zeros(int(inside.sum())))
    assert np.array_equal(out[~inside], e[~inside])
    assert np.array_equal(deadband(e, np.zeros(5)), e)  # exact: nothing changes


@pytest.mark.parametrize(("part", "index"), [("position_m", 0), ("orientation_rad", 2),
                                         ("curvature_per_m", 3), ("curvature_per_m", 4)])
def test_within_tolerance_needs_the_margin(robot, part, index):
    tol = robot.tolerances
    limit = getattr(tol, part)
    # the position's margin is the larger of the x and y deviations'
    margin = DECISION_Z * (max(SIGMA[0], SIGMA[1]) if index == 0 else SIGMA[index])
    for offset, expected in ((limit - 0.5 * margin, False), (limit - 1.5 * margin, True)):
        q = TARGET.copy()
        q[index] += offset
        assert task_error(q, TARGET).within(tol)  # within the plain tolerance either way
        assert confidently_within(q, TARGET, SIGMA, tol) is expected


def test_without_a_covariance_the_plain_rule_holds(robot):
    rng = np.random.default_rng(2)
    tol = robot.tolerances
    for _ in range(200):
        q = TARGET + rng.normal(0, 1, 5) * np.array([2e-3, 2e-3, 0.02, 1.0, 1.0])
        assert confidently_within(q, TARGET, q_sigma(None), tol) == task_error(
            q, TARGET).within(tol)
    cov = np.diag(SIGMA**2)
    np.testing.assert_allclose(q_sigma(cov), SIGMA)


def test_a_curvature_dead_band_is_at_least_the_soft_resolution():
    cov = np.diag(SIGMA**2)
    band = decision_sigma(cov, 0.19)
    # the pose keeps its own sigma; each curvature the larger of its own and the resolution
    np.testing.assert_allclose(band, [SIGMA[0], SIGMA[1], SIGMA[2], 0.19, 0.19])
    wide = decision_sigma(np.diag(np.r_[SIGMA[:3], 0.3, 0.1] ** 2), 0.19)
    np.testing.assert_allclose(wide[3:], [0.3, 0.19])
    e = np.array([0.0, 0.0, 0.0, 0.3, -0.5])
    np.testing.assert_array_equal(deadband(e, band), [0.0, 0.0, 0.0, 0.0, -0.5])
    # the exact configuration: no band at all, whatever the resolution
    assert not np.any(decision_sigma(None, 0.19))
