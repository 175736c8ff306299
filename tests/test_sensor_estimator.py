"""The robot's estimator (twosr_mpc.estimators.sensor): the configuration passed on, the
thermal filter's decisions with their margins, and the learnt dwell after a bend that moved
nothing."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twosr_mpc.config.suites import find_case
from twosr_mpc.errors import InputError
from twosr_mpc.estimators import SensorEstimator, SensorOptions
from twosr_mpc.loop.interfaces import Command, Measurement
from twosr_mpc.model.sensors import adc_counts
from twosr_mpc.model.thermal import FibreThermal

#: The control period of these tests (s).
DT_S = 0.02
#: Readings are noiseless here: the filter's decisions are the subject, not its noise.
HEAT_S = 130.0


def _measure(robot, sim: FibreThermal, t_s: float, q: np.ndarray) -> Measurement:
    return Measurement(t_s, q.copy(), adc_counts(robot, sim.measured_c),
                       np.array(sim.heater_current_a), np.zeros(4))


def _heat_until_soft(robot, est: SensorEstimator, sim: FibreThermal, q: np.ndarray,
                     u: Command, t_s: float) -> float:
    soft = np.array([robot.thermal.soft_setpoint_c, robot.thermal.rigid_setpoint_c])
    x = est._last
    while x is None or x.stiffness[0] != "soft":
        assert t_s < HEAT_S, "never soft"
        sim.step(soft, DT_S)
        t_s += DT_S
        x = est.make_step(u, _measure(robot, sim, t_s, q))
    return t_s


def test_soft_only_after_the_dwell_and_a_bend_that_moves_nothing_retries_it(robot):
    task = find_case("paper-2", robot)
    est = SensorEstimator(robot, options=SensorOptions(soft_dwell_s=2.0, retry_s=1.5))
    sim = FibreThermal(robot)
    q = np.asarray(task.start_q, dtype=float)
    est.reset(task, _measure(robot, sim, 0.0, q))
    hold = Command((1, 0), np.zeros(5))
    t = _heat_until_soft(robot, est, sim, q, hold, 0.0)
    confident = est._molten_since[0]
    assert confident is not None and t - confident == pytest.approx(2.0, abs=DT_S)
    # a bend is asked of the soft segment and the camera sees nothing move
    bend = Command((1, 0), np.array([0.02, 0.0, 0.0, 0.0, 0.0]))
    sim.step(np.array([robot.thermal.soft_setpoint_c] * 2), DT_S)
    x = est.make_step(bend, _measure(robot, sim, t + DT_S, q))
    assert x.stiffness[0] == "transitioning" and est.failed_bends == [1, 0]
    assert x.soft_wait_s[0] == pytest.approx(1.5)
    # both segments' next melts wait as long as this one needed (they are built alike)
    learnt = t + DT_S - confident + 1.5
    assert est.dwell_s == pytest.approx((learnt, learnt))
    # tried again retry_s later, not after a whole new dwell
    t2 = _heat_until_soft(robot, est, sim, q, hold, t + DT_S)
    assert t2 - (t + DT_S) == pytest.approx(1.5, abs=DT_S)
    assert est._molten_since[0] == confident


def test_bends_that_never_move_are_left_to_the_watchdog_after_max_dwell(robot):
    """A bend that never moves (a stalled wheel) is retried every retry_s until max_dwell_s
    after the filter was first confident; then the segment stays soft, and the commanded motion
    that gets nowhere is the loop's watchdog's to end."""
    task = find_case("paper-2", robot)
    retry, limit = 0.1, 1.0
    est = SensorEstimator(robot, options=SensorOptions(soft_dwell_s=0.0, retry_s=retry,
                                                       max_dwell_s=limit))
    sim = FibreThermal(robot)
    q = np.asarray(task.start_q, dtype=float)
    est.reset(task, _measure(robot, sim, 0.0, q))
    t = _heat_until_soft(robot, est, sim, q, Command((1, 0), np.zeros(5)), 0.0)
    confident = est._molten_since[0]
    bend = Command((1, 0), np.array([0.02, 0.0, 0.0, 0.0, 0.0]))
    states = []
    n = int(round(3 * limit / DT_S))
    for k in range(n):
        x = est.make_step(bend, _measure(robot, sim, t + (k + 1) * DT_S, q))
        states.append(x.stiffness[0])
    # one failure per retry while within max_dwell_s of the first confident call
    assert est.failed_bends[0] == pytest.approx(limit / (retry + DT_S), abs=2)
    assert est.failed_bends[1] == 0
    assert est.dwell_s[0] == pytest.approx(limit)  # it grew no further
    last = int(round((confident + limit + retry - t) / DT_S)) + 1
    assert set(states[last:]) == {"soft"}  # the bend asked and refused, soft all the same
    assert "transitioning" in states[:last]


def test_a_bend_that_moves_keeps_the_segment_soft(robot):
    from twosr_mpc.model.kinematics import get_kinematics

    task = find_case("paper-2", robot)
    est = SensorEstimator(robot, options=SensorOptions(soft_dwell_s=0.0))
    sim = FibreThermal(robot)
    q = np.asarray(task.start_q, dtype=float)
    est.reset(task, _measure(robot, sim, 0.0, q))
    t = _heat_until_soft(robot, est, sim, q, Command((1, 0), np.zeros(5)), 0.0)
    v = np.array([0.02, 0.0, 0.0, 0.0, 0.0])
    q2 = q + get_kinematics(robot).jacobian(q, (1, 0)) @ v * DT_S
    x = est.make_step(Command((1, 0), v), _measure(robot, sim, t + DT_S, q2))
    assert x.stiffness[0] == "soft" and est.failed_bends == [0, 0]


def test_the_estimator_needs_thermistors(robot):
    task = find_case("paper-1", robot)
    est = SensorEstimator(robot)
    with pytest.raises(InputError, match="needs thermistor readings"):
        est.reset(task, Measurement(0.0, np.asarray(task.start_q)))
    with pytest.raises(InputError, match="sensor option probe_ratio"):
        SensorOptions(probe_ratio=2.0)
    with pytest.raises(InputError, match="sensor option retry_s"):
        SensorOptions(retry_s=-1.0)


#: How long a warm hold is watched (s): past the warm set-point's settling.
WARM_WATCH_S = 100.0


def test_a_segment_kept_warm_is_estimated_rigid_throughout(robot):
    """The MPC keeps an anchor warm, 2 K below its solidus, and bends the other against it only
    while the estimator calls it rigid: on a true robot that heats faster than the model
    (sampled robot 2), the estimate stays rigid all the while, as the truth does."""
    from twosr_mpc.config.variation import sample_robot
    from twosr_mpc.estimators import default_estimator
    from twosr_mpc.plants.thermal import ThermalPlant

    task = find_case("paper-1", robot)
    plant = ThermalPlant(sample_robot(robot, 2))
    y = plant.reset(task.start_q)
    est = default_estimator(robot, y)
    est.reset(task, y)
    u = Command((0, 0), np.zeros(5), warm=(True, True))
    for _ in range(int(WARM_WATCH_S / plant.dt_s)):
        y = plant.make_step(u)
        x = est.make_step(u, y)
        assert x.stiffness == ("rigid", "rigid") == plant.stiffness
    assert np.all(plant.thermal.measured_c > robot.thermal.warm_setpoint_c - 1.0)


def test_under_the_camera_the_estimate_carries_its_covariance_and_resolution(robot):
    """Without a configuration in the reading (the camera), the estimator runs the filter from
    the task's start: the estimate has a covariance and the filter's resolution of a soft
    curvature; with the exact configuration, neither."""
    from twosr_mpc.estimators.configuration import ConfigurationEKF
    from twosr_mpc.model.camera import Camera

    task = find_case("paper-2", robot)
    q = np.asarray(task.start_q, dtype=float)
    sim = FibreThermal(robot)
    exact = SensorEstimator(robot)
    x = exact.reset(task, _measure(robot, sim, 0.0, q))
    assert x.q_covariance is None and x.soft_curvature_sigma == 0.0
    cam = Camera(robot, np.random.default_rng(0))
    cam.reset(0.0, q)
    y0 = dataclasses.replace(_measure(robot, sim, 0.0, q), q=None,
                             frames=tuple(cam.step(0.0, q)))
    est = SensorEstimator(robot)
    x = est.reset(task, y0)
    assert x.q_covariance is not None and np.all(np.diag(x.q_covariance) > 0)
    assert x.soft_curvature_sigma == pytest.approx(
        ConfigurationEKF(robot).soft_curvature_resolution(), rel=1e-12)
    assert x.soft_curvature_sigma > 0


@pytest.mark.parametrize(("melt", "sigma", "mode"), [
    # the MPC bends VSS2 while it heats VSS1 (still solid): Case 1 of LU2, not both soft
    ((0.0, 1.0), (1, 1), (0, 1)),
    ((0.2, 1.0), (1, 1), (0, 1)),
    # both molten: a both-soft body, whatever the command or the labels say
    ((0.97, 1.0), (1, 0), (1, 1)),
    # greedy bends VSS2 with both LUs (Case 1 and Case 2): VSS1 stays rigid
    ((0.0, 1.0), (0, 1), (0, 1)),
    # neither looks molten but the wheels of a bend turn: the command's stiffness
    ((0.3, 0.1), (1, 0), (1, 0)),
])
def test_a_bend_moves_the_segments_likely_molten(melt, sigma, mode):
    from twosr_mpc.estimators.sensor import bend_mode

    assert bend_mode(np.array(melt), sigma) == mode
