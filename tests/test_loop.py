"""The loop's rooms: the interfaces, the estimator in the loop, the control period handed from
the plant to the controllers, and the one home of each shared concept (input columns, wheel
limit scaling, RK4, running the thermal model until a state)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from twosr_mpc.config.params import CONTROL_PERIOD_S
from twosr_mpc.config.suites import find_case
from twosr_mpc.controllers import GreedyOptions, GreedyPlanner, MPCPlanner, make_planner
from twosr_mpc.controllers.mpc.motion import MotionOptions, MotionPlanner
from twosr_mpc.errors import InputError
from twosr_mpc.estimators import (
    CommandedStiffness,
    OpenLoopThermal,
    SensorEstimator,
    default_estimator,
)
from twosr_mpc.loop.interfaces import Controller, Estimate, Estimator, Measurement, Plant
from twosr_mpc.loop.simulator import run
from twosr_mpc.model.kinematics import get_kinematics, rk4_step
from twosr_mpc.model.modes import (
    MODES,
    RIGID,
    RIGID_COLUMNS,
    SOFT_COLUMNS,
    input_columns,
    motion_mode,
)
from twosr_mpc.model.thermal import FibreThermal, time_until
from twosr_mpc.model.wheels import wheel_limit_factor
from twosr_mpc.plants import IdealPlant, PlantOptions, ThermalPlant, make_plant
from twosr_mpc.simulate import solve

#: RK4's relative error on x' = -x over one step h is h^5 / 120 to leading order; at h = 0.1
#: that is 8.3e-8, so 1e-7 bounds it (and the explicit Euler step's 4.8e-3 does not pass).
RK4_STEP_ERROR = 1e-7
#: The step's result through CasADi against the same formula in numpy: rounding only.
RK4_ROUNDING = 1e-12
#: Steps of the short ideal-plant run used below (0.5 s of paper-1).
SHORT_STEPS = 25


def test_one_table_of_input_columns():
    assert input_columns(RIGID) == RIGID_COLUMNS == (2, 3, 4)
    for mode in MODES[1:]:
        assert input_columns(mode) == SOFT_COLUMNS == (0, 1)
    assert set(RIGID_COLUMNS).isdisjoint(SOFT_COLUMNS)


@pytest.mark.parametrize(("stiffness", "mode", "columns"), [
    (("rigid", "rigid"), (0, 0), [2, 3, 4]),
    (("soft", "rigid"), (1, 0), [0, 1]),
    (("rigid", "soft"), (0, 1), [0, 1]),
    (("soft", "soft"), (1, 1), [0, 1]),
    (("soft", "transitioning"), (0, 0), []),  # a part-molten segment anchors nothing
    (("transitioning", "soft"), (0, 0), []),
    (("transitioning", "rigid"), (0, 0), []),
    (("rigid", "transitioning"), (0, 0), []),
    (("transitioning", "transitioning"), (0, 0), []),
])
def test_motion_mode_of_each_stiffness_state(stiffness, mode, columns):
    assert motion_mode(stiffness) == (mode, columns)


def test_wheel_limit_factor():
    omega = np.array([1.0, -4.0, 2.0, 0.0])
    assert wheel_limit_factor(omega, 10.0) == 1.0
    assert wheel_limit_factor(omega, 2.0) == pytest.approx(0.5, rel=0, abs=0)
    assert np.max(np.abs(omega * wheel_limit_factor(omega, 2.0))) == 2.0
    assert wheel_limit_factor(omega, 4.0) == 1.0  # at the limit: not scaled
    assert wheel_limit_factor(omega * (1 + 1e-12), 4.0, rtol=1e-9) == 1.0
    assert wheel_limit_factor(omega * (1 + 1e-6), 4.0, rtol=1e-9) < 1.0


def test_rk4_step_against_the_exponential():
    h = 0.1
    x1 = rk4_step(lambda x: -x, np.array([1.0, 2.0]), h)
    exact = np.exp(-h) * np.array([1.0, 2.0])
    assert np.allclose(x1, exact, rtol=RK4_STEP_ERROR, atol=0)
    assert not np.allclose((1 - h) * np.array([1.0, 2.0]), exact, rtol=RK4_STEP_ERROR, atol=0)


def test_the_kinematics_step_is_rk4_step(robot):
    kin = get_kinematics(robot, "exact")
    q = np.array([0.2, 0.25, 0.3, 12.0, -7.0])
    v = np.array([0.01, -0.004, 0.0, 0.0, 0.0])
    dt = 0.05
    by_step = np.asarray(kin.step(q, (1, 0), v, dt)).ravel()
    by_hand = rk4_step(lambda x: np.asarray(kin.qdot(x, (1, 0), v)).ravel(), q, dt)
    assert np.allclose(by_step, by_hand, rtol=0, atol=RK4_ROUNDING)


def test_time_until_steps_in_place_and_gives_up(robot):
    th = robot.thermal
    soft = np.full(2, th.soft_setpoint_c)
    sim = FibreThermal(robot)
    assert time_until(sim, soft, lambda s: True, 0.5, 10.0) == 0.0
    took = time_until(sim, soft, lambda s: s.stiffness[0] == "soft", 0.5, 10 * th.melt_time_s)
    assert 0.5 * th.melt_time_s < took < 2 * th.melt_time_s
    assert took / 0.5 == pytest.approx(round(took / 0.5), abs=1e-9)  # whole steps
    assert sim.stiffness[0] == "soft" and sim.time_s == pytest.approx(took)
    cold = FibreThermal(robot)
    assert math.isinf(time_until(cold, soft, lambda s: s.stiffness[0] == "soft", 0.5, 5.0))
    assert cold.time_s == pytest.approx(5.0)


def test_the_parts_meet_the_protocols(robot):
    assert isinstance(make_plant(robot, "exact", "thermal"), Plant)
    assert isinstance(make_plant(robot, "exact", "ideal"), Plant)
    assert isinstance(CommandedStiffness(), Estimator)
    assert isinstance(OpenLoopThermal(robot), Estimator)
    assert isinstance(GreedyPlanner(robot), Controller)


class _Recorder:
    """An estimator that shifts the measured heading by a constant, to see what the controller
    acts on, and counts its calls."""

    def __init__(self, shift: float) -> None:
        self.shift = shift
        self.resets = 0
        self.steps = 0

    def _shifted(self, x: Estimate) -> Estimate:
        q = x.q.copy()
        q[2] += self.shift
        return dataclasses.replace(x, q=q)

    def reset(self, task, y0: Measurement) -> Estimate:
        self.resets += 1
        return self._shifted(CommandedStiffness().reset(task, y0))

    def make_step(self, u, y: Measurement) -> Estimate:
        self.steps += 1
        return self._shifted(CommandedStiffness().make_step(u, y))


class _Spy:
    """A controller that records the headings it is given and asks for nothing."""

    name = "spy"

    def __init__(self, robot) -> None:
        self.robot = robot
        self.seen: list[float] = []

    def reset(self, task) -> None:
        self.seen = []

    def make_step(self, x: Estimate):
        from twosr_mpc.loop.interfaces import Command

        self.seen.append(float(x.q[2]))
        return Command(RIGID, np.zeros(5))


@pytest.mark.closed_loop
def test_the_controller_acts_on_the_estimate(robot):
    task = find_case("paper-1", robot)
    spy, est = _Spy(robot), _Recorder(shift=0.5)
    res = run(spy, task, IdealPlant(robot), max_time_s=SHORT_STEPS * CONTROL_PERIOD_S,
              estimator=est)
    assert est.resets == 1 and est.steps == SHORT_STEPS
    assert len(spy.seen) == SHORT_STEPS
    assert np.allclose(spy.seen, task.start_q[2] + 0.5)  # the estimate, not the measurement
    assert np.allclose(res.q[:, 2], task.start_q[2])  # the plant recorded its own truth
    assert res.plant == "ideal" and res.status == "max_time"


@pytest.mark.closed_loop
def test_the_default_estimator_fits_the_plants_sensors(robot):
    task = find_case("paper-1", robot)
    spy = _Spy(robot)
    run(spy, task, IdealPlant(robot), max_time_s=SHORT_STEPS * CONTROL_PERIOD_S)
    assert np.allclose(spy.seen, task.start_q[2])
    ideal, thermal = IdealPlant(robot), ThermalPlant(robot)
    assert isinstance(default_estimator(robot, ideal.reset(task.start_q)), CommandedStiffness)
    assert isinstance(default_estimator(robot, thermal.reset(task.start_q)), SensorEstimator)


@pytest.mark.closed_loop
def test_controllers_receive_the_plants_period(robot):
    assert PlantOptions().dt_s == CONTROL_PERIOD_S == IdealPlant(robot).dt_s
    greedy = make_planner("greedy", robot, dt_s=0.01)
    assert isinstance(greedy, GreedyPlanner) and greedy.step_s == 0.01
    assert GreedyPlanner(robot, options=GreedyOptions(step_s=0.05), dt_s=0.01).step_s == 0.05
    mpc = make_planner("mpc", robot, dt_s=0.04)
    assert isinstance(mpc, MPCPlanner)
    assert mpc.motion.options.step == 0.04 and mpc.drive.dt_s == 0.04
    assert mpc._greedy.step_s == 0.04
    assert MotionPlanner(robot, options=MotionOptions(step_s=None), dt_s=0.03).options.step == 0.03
    assert MotionPlanner(robot, options=MotionOptions(step_s=0.1), dt_s=0.03).options.step == 0.1
    with pytest.raises(InputError, match="step_s is None"):
        _ = MotionOptions(step_s=None).step
    with pytest.raises(InputError, match="control period dt_s"):
        GreedyPlanner(robot, dt_s=0.0)


@pytest.mark.closed_loop
def test_solve_hands_the_period_on(robot):
    plant = ThermalPlant(robot, "exact", PlantOptions(dt_s=0.04))
    assert plant.dt_s == 0.04
    res = solve(find_case("paper-1", robot), robot, "greedy", plant="ideal",
                plant_options=PlantOptions(dt_s=0.04), max_time_s=0.4)
    assert np.allclose(np.diff(res.t), 0.04)
    assert res.planner == "greedy"


def test_solve_defaults_to_the_mpc_like_the_command_line():
    import inspect

    from twosr_mpc.cli import build_parser
    from twosr_mpc.controllers import PLANNERS

    default = inspect.signature(solve).parameters["planner"].default
    assert default == PLANNERS[0] == "mpc"
    args = build_parser().parse_args(["solve", "--case", "paper-1"])
    assert args.planner == default


#: The numeric spiral radius against the symbolic one through CasADi: rounding only.
RADIUS_ROUNDING = 1e-15


def test_one_spiral_radius(robot):
    from twosr_mpc.model.spiral import rho_sym, spiral_radius_m

    eps = robot.spiral.abs_smoothing_rad
    length = robot.geometry.segment_length_m
    for kappa in (-40.0, 0.0, 3.0, 60.0):
        smoothed = math.sqrt((kappa * length) ** 2 + eps**2) - eps
        for k in (1, 2, 3):
            assert spiral_radius_m(smoothed, k, robot) == pytest.approx(
                float(rho_sym(kappa, k, robot)), rel=RADIUS_ROUNDING, abs=0)
    assert spiral_radius_m(0.5, 1, robot) > spiral_radius_m(1.0, 1, robot)  # shrinks as it bends


def test_the_truth_within_three_sigma_is_judged_per_coordinate():
    """The loop's record of the estimate's consistency: a coordinate counts when the truth is
    within 3 sigma of the estimate (the heading's difference wrapped); no covariance, no
    record."""
    from twosr_mpc.loop.simulator import _within_3_sigma

    sd = np.array([1e-3, 1e-3, 0.01, 0.5, 0.5])
    est = Estimate(0.0, np.array([0.0, 0.0, math.pi - 0.01, 10.0, -10.0]),
                   ("rigid", "rigid"), q_covariance=np.diag(sd**2))
    truth = np.array([2.9e-3, -3.1e-3, -math.pi + 0.015, 11.4, -11.6])
    # x 2.9 sigma in, y 3.1 out, heading 2.5 sigma across the wrap, kappa1 2.8, kappa2 3.2
    assert _within_3_sigma(est, truth).tolist() == [True, False, True, True, False]
    assert _within_3_sigma(dataclasses.replace(est, q_covariance=None), truth) is None
