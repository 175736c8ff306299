"""The thermal plant and the closed loop through it: stiffness follows the heaters, faults end
the task with a named status, slip noise is seeded."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twosr_mpc import InputError
from twosr_mpc.config.tasks import Task
from twosr_mpc.controllers import GreedyPlanner
from twosr_mpc.loop.interfaces import Command
from twosr_mpc.loop.simulator import run
from twosr_mpc.model.modes import RIGID, motion_mode
from twosr_mpc.model.thermal import transition_times
from twosr_mpc.plants.faults import FaultSpec
from twosr_mpc.plants.thermal import PlantOptions, ThermalPlant
from twosr_mpc.simulate import solve


def test_motion_mode_table():
    assert motion_mode(("rigid", "rigid")) == (RIGID, [2, 3, 4])
    assert motion_mode(("soft", "rigid")) == ((1, 0), [0, 1])
    assert motion_mode(("rigid", "soft")) == ((0, 1), [0, 1])
    assert motion_mode(("soft", "soft")) == ((1, 1), [0, 1])
    # a part-molten segment anchors nothing and bends not: nothing moves
    assert motion_mode(("soft", "transitioning"))[1] == []
    assert motion_mode(("transitioning", "soft"))[1] == []
    assert motion_mode(("transitioning", "rigid"))[1] == []
    assert motion_mode(("transitioning", "transitioning"))[1] == []


#: Melt fractions of a part-molten neighbour: barely molten, half and nearly all.
PART_MOLTEN = (0.01, 0.5, 0.99)


@pytest.mark.parametrize("fraction", PART_MOLTEN)
@pytest.mark.parametrize("bent", [0, 1])
def test_a_bend_beside_a_part_molten_segment_moves_nothing(robot, fraction, bent):
    """The molten segment's own LU pushes, the other LU too, with the neighbour a slurry of
    ``fraction`` molten: neither the curvatures nor the body pose change."""
    from twosr_mpc.model.thermal import FibreThermal

    plant = ThermalPlant(robot)
    q0 = np.array([0.01, -0.02, 0.3, 5.0, -5.0])
    plant.reset(q0)
    melt = [1.0, 1.0]
    melt[1 - bent] = fraction
    plant.thermal = FibreThermal(robot, initial_melt=melt)
    assert plant.stiffness[bent] == "soft" and plant.stiffness[1 - bent] == "transitioning"
    push = Command((1, 1), np.array([0.02, -0.02, 0.02, 0.01, 0.1]))
    for _ in range(25):
        y = plant.make_step(push)
        np.testing.assert_array_equal(y.q, q0)
    assert plant.stiffness[1 - bent] == "transitioning"  # still part-molten throughout


def test_the_measurement_holds_sensors_only(robot):
    """No melt fraction, no stiffness: the thermistors through the ADC, the heater currents,
    the encoders, the configuration (exact) or the camera's frames."""
    import dataclasses

    from twosr_mpc.loop.interfaces import Measurement

    names = {f.name for f in dataclasses.fields(Measurement)}
    assert names == {"t_s", "q", "thermistor_counts", "heater_current_a", "wheel_speed_rad_s",
                     "fault", "frames"}
    y = ThermalPlant(robot).reset(np.zeros(5))
    assert y.thermistor_counts.dtype.kind == "i" and y.thermistor_counts.shape == (2,)
    assert np.all((0 <= y.thermistor_counts) & (y.thermistor_counts < 1 << 12))


#: Readings of the thermistor channel at the room temperature, to see the noise.
NOISE_READINGS = 400
#: Allowed relative error of the readings' standard deviation against the robot file's noise
#: with the quantisation (counts of 0.81 mV; 400 readings give a ~4 % sampling error).
NOISE_SIGMA_RTOL = 0.15


def test_thermistor_readings_carry_the_robot_files_noise(robot):
    from twosr_mpc.model.sensors import counts_voltage_v

    plant = ThermalPlant(robot)
    plant.reset(np.zeros(5))
    hold = Command((0, 0), np.zeros(5))
    volts = np.array([counts_voltage_v(robot, plant.make_step(hold).thermistor_counts)
                      for _ in range(NOISE_READINGS)])
    lsb = robot.thermal.adc_reference_v / (1 << robot.thermal.adc_bits)
    expected = math.sqrt(robot.thermal.thermistor_noise_v ** 2 + lsb ** 2 / 12)
    # the rigid set-point (25 C) is above the room: the reading drifts, so difference it
    assert np.std(np.diff(volts[:, 0])) / math.sqrt(2) == pytest.approx(
        expected, rel=NOISE_SIGMA_RTOL)
    # the noise is seeded with the plant
    assert np.array_equal(_counts(robot, 0), _counts(robot, 0))
    assert not np.array_equal(_counts(robot, 0), _counts(robot, 1))


def _counts(robot, seed: int) -> np.ndarray:
    plant = ThermalPlant(robot, options=PlantOptions(seed=seed))
    plant.reset(np.zeros(5))
    return np.array([plant.make_step(Command((0, 0), np.zeros(5))).thermistor_counts
                     for _ in range(20)])


def _hold(plant: ThermalPlant, command: Command, seconds: float):
    ys = []
    for _ in range(int(round(seconds / plant.dt_s))):
        ys.append(plant.make_step(command))
    return ys


@pytest.mark.closed_loop
def test_segment_bends_only_when_molten(robot):
    plant = ThermalPlant(robot)
    q0 = np.array([0.0, 0.0, 0.0, 10.0, -5.0])
    plant.reset(q0)
    bend = Command((1, 0), np.array([0.02, 0.0, 0.0, 0.0, 0.0]))
    states, kappas = [], []
    for _ in range(int(round(1.3 * transition_times(robot)["melt_s"] / plant.dt_s))):
        y = plant.make_step(bend)
        states.append(plant.stiffness[0])
        kappas.append(y.q[3])
    assert states[0] == "rigid" and states[-1] == "soft"
    assert "transitioning" in states
    first_soft = states.index("soft")
    # kappa1 is untouched until the segment is fully molten, then it bends
    assert np.all(np.asarray(kappas[: first_soft]) == q0[3])
    assert kappas[-1] > q0[3] + 1.0


def test_rigid_driving_while_heating(robot):
    """A heating segment is still solid: the robot may drive rigidly meanwhile."""
    plant = ThermalPlant(robot)
    plant.reset(np.zeros(5))
    drive = Command((1, 0), np.array([0.0, 0.0, 0.02, 0.0, 0.0]))
    ys = _hold(plant, drive, 5.0)
    assert plant.stiffness == ("rigid", "rigid")
    assert ys[-1].q[0] > 0.05  # drove forward
    assert plant.thermal.temperature_c[0] > robot.thermal.ambient_c + 1.0  # and heated


@pytest.mark.closed_loop
def test_nothing_moves_a_transitioning_segment(robot):
    plant = ThermalPlant(robot)
    plant.reset(np.zeros(5))
    heat = Command((1, 0), np.zeros(5))
    y = plant.measure()
    while plant.stiffness[0] != "transitioning":
        y = plant.make_step(heat)
    q_before = y.q.copy()
    push = Command((1, 0), np.array([0.02, 0.02, 0.02, 0.0, 0.1]))
    for _ in range(50):
        y = plant.make_step(push)
        if plant.stiffness[0] != "transitioning":
            break
        np.testing.assert_array_equal(y.q, q_before)


@pytest.mark.parametrize("name", [f"paper-{i}" for i in range(1, 6)])
@pytest.mark.closed_loop
def test_greedy_reaches_paper_tasks_through_thermal_plant(robot, greedy_paper, name):
    res = greedy_paper(name)
    assert res.success, res.status
    assert res.stiffness[-1] == ("rigid", "rigid")
    assert res.part_molten_moves == 0  # nothing moved while a segment was part-molten
    melt = transition_times(robot)["melt_s"]
    # at least one melt and one solidification are inside the task time
    assert res.task_time_s > melt
    assert res.heater_energy_j > 0
    assert np.all(np.abs(res.wheel_speed_rad_s) <= robot.motors.max_wheel_speed_rad_s + 1e-6)
    d = res.to_dict()
    for key in ("temperature_c", "melt_fraction", "heater_current_a"):
        assert len(d["trajectory"][key]) == len(d["trajectory"]["t"])
    assert d["heater_energy_j"] == pytest.approx(res.heater_energy_j)


def _short_task(robot) -> Task:
    return Task.from_arrays("bend", [0, 0, 0, 0, 0], [0, 0, 0, 15.0, 0], robot)


@pytest.mark.parametrize(
    ("fault", "status"),
    [
        (FaultSpec("heater_open", 0), "heater_fault"),
        (FaultSpec("thermistor_open", 0, 5.0), "thermistor_fault"),
        (FaultSpec("thermistor_stuck", 0, 0.0), "heater_fault"),
    ],
)
@pytest.mark.closed_loop
def test_thermal_faults_end_with_a_named_status(robot, fault, status):
    options = PlantOptions(faults=(fault,))
    res = solve(_short_task(robot), robot, "greedy", plant_options=options, max_time_s=600)
    assert res.status == status and not res.success
    assert len(res.t) > 1 and np.all(np.isfinite(res.q))  # the trajectory so far is kept
    assert res.t[-1] < 600


#: The chattering of the failure the transition timer must catch: the heater 2 s on, 8 s off,
#: once the reading is near the melting plateau (the alloy 65-85 % molten, never all).
CHATTER_ON_S, CHATTER_OFF_S = 2.0, 8.0


def _chatter_until_fault(plant: ThermalPlant, max_s: float) -> tuple[float | None, float, int]:
    """Heat VSS1, then toggle its heater as the failure did; (time the reading entered the
    mushy band, time of the fault or the end, the heater switches)."""
    th = plant.robot.thermal
    plant.reset(np.zeros(5))
    entered, start = None, None
    steps = int(round(max_s / plant.dt_s))
    for _ in range(steps):
        reading = float(plant.thermal.measured_c[0])
        if entered is None and reading > th.solidus_c - plant.options.settled_band_c:
            entered = plant.t_s
        if start is None and reading > th.solidus_c + 0.5:
            start = plant.t_s
        on = start is None or (plant.t_s - start) % (CHATTER_ON_S + CHATTER_OFF_S) < CHATTER_ON_S
        y = plant.make_step(Command((int(on), 0), np.zeros(5)))
        if y.fault is not None:
            assert y.fault == "transition_timeout"
            return entered, plant.t_s, plant.heater_switches[0]
    return entered, plant.t_s, plant.heater_switches[0]


def test_transition_timeout_is_not_restarted_by_toggling_the_heater(robot):
    """The failure of a controller blind to the room (17.6 C, a model of 22 C): its heater goes
    2 s on, 8 s off and the alloy never melts fully. The reading stays in the mushy band, so the
    timer, which restarts only when the reading enters another band, fires a stated time after
    it entered: factor x (melt + solidify) of the plant's segments, whatever the toggling."""
    import dataclasses

    from twosr_mpc.model.thermal_nodes import nodal_transition_times

    cold = dataclasses.replace(robot, thermal=dataclasses.replace(robot.thermal, ambient_c=17.6))
    options = PlantOptions(transition_timeout_factor=0.5)
    plant = ThermalPlant(cold, options=options)
    times = nodal_transition_times(cold, cold.thermal.ambient_c)
    limit = 0.5 * (times["melt_s"] + times["solidify_s"])
    entered, fired, switches = _chatter_until_fault(plant, 4 * limit)
    assert plant.fault == "transition_timeout"
    assert entered is not None
    assert fired == pytest.approx(entered + limit, abs=2 * plant.dt_s)
    assert switches > 10  # it chattered all the while, and the timer ran on


@pytest.mark.closed_loop
def test_stalled_wheel_is_kept_in_the_trajectory(robot):
    task = Task.from_arrays("drive", [0, 0, 0, 0, 0], [0.05, 0.02, 0.3, 0, 0], robot)
    options = PlantOptions(faults=(FaultSpec("wheel_stall", 1),))
    res = solve(task, robot, "greedy", plant_options=options, max_time_s=60)
    assert np.all(res.wheel_speed_rad_s[:-1, 1] == 0.0)
    assert np.all(np.isfinite(res.q))
    assert res.status in ("reached", "stalled", "max_time")


@pytest.mark.closed_loop
def test_slip_noise_is_seeded(robot):
    task = Task.from_arrays("drive", [0, 0, 0, 0, 0], [0.05, 0.02, 0.3, 0, 0], robot)

    def go(seed):
        return solve(task, robot, "greedy", max_time_s=60,
                     plant_options=PlantOptions(slip_sigma=0.2, seed=seed))

    a, b, c = go(1), go(1), go(2)
    np.testing.assert_array_equal(a.q, b.q)
    assert not np.array_equal(a.q[: len(c.q)], c.q[: len(a.q)])
    assert a.success and c.success  # closed loop absorbs the slip


def test_plant_options_are_validated():
    with pytest.raises(InputError, match="unknown fault 'fire'"):
        FaultSpec("fire", 0)
    with pytest.raises(InputError, match="needs an index from 0 to 1"):
        FaultSpec("heater_open", 2)
    with pytest.raises(InputError, match="slip_sigma must be"):
        PlantOptions(slip_sigma=-1.0)
    with pytest.raises(InputError, match="plant dt must be"):
        PlantOptions(dt_s=0.0)
    with pytest.raises(InputError, match="starts with both segments rigid"):
        ThermalPlant(__import__("twosr_mpc").load_robot()).reset(np.zeros(5), (1, 0))


def test_run_rejects_bad_time_limit(robot):
    with pytest.raises(InputError, match="max_time must be"):
        run(GreedyPlanner(robot), _short_task(robot), ThermalPlant(robot), max_time_s=float("nan"))


def _bend_vss1_until_fault(robot, plant_kind: str, q0: np.ndarray) -> list:
    """Heat VSS1 (thermal plant) and bend it ever more negative by its own LU until the plant
    reports a fault; the measurements of the bend."""
    from twosr_mpc.plants.ideal import IdealPlant

    if plant_kind == "ideal":
        plant = IdealPlant(robot)
        plant.reset(q0, (1, 0))
    else:
        plant = ThermalPlant(robot)
        plant.reset(q0)
        while plant.stiffness[0] != "soft":  # heat VSS1 until it is molten, wheels still
            plant.make_step(Command((1, 0), np.zeros(5)))
    ys = []
    for _ in range(2000):
        ys.append(plant.make_step(Command((1, 0), np.array([-0.02, 0.0, 0.0, 0.0, 0.0]))))
        if ys[-1].fault is not None:
            break
    return ys


#: The plants of the bends below; the thermal one first melts VSS1 (seconds of stepping).
PLANT_KINDS = ["ideal", pytest.param("thermal", marks=pytest.mark.closed_loop)]


@pytest.mark.parametrize("plant_kind", PLANT_KINDS)
def test_a_bend_that_curls_the_lus_into_each_other_stops_with_lu_collision(robot, plant_kind):
    """VSS1 bent ever further towards VSS2's curl: the blocks touch, the motion stops there and
    the run ends with the fault; every state on the way is physical."""
    from twosr_mpc.model.collision import lus_overlap

    ys = _bend_vss1_until_fault(robot, plant_kind, np.array([0.25, 0.25, 0.0, -30.0, -40.0]))
    assert not any(lus_overlap(y.q, robot) for y in ys)
    assert ys[-1].fault == "lu_collision"
    assert ys[-1].q[3] < -45.0  # it got close: the blocks touch near kappa1 = -48.6 1/m


@pytest.mark.parametrize("plant_kind", PLANT_KINDS)
def test_a_bend_that_curls_a_block_into_the_other_segment_stops(robot, plant_kind):
    """VSS1 curled back over the middle link while VSS2 is nearly straight: the LU blocks stay
    apart, but LU1 would sweep through segment 2; the motion stops where they touch."""
    from twosr_mpc.model.collision import lus_overlap, self_collision

    ys = _bend_vss1_until_fault(robot, plant_kind, np.array([0.25, 0.25, 0.0, -60.0, -8.0]))
    assert all(self_collision(y.q, robot) is None for y in ys)
    assert ys[-1].fault == "lu_collision"
    assert not lus_overlap(ys[-1].q, robot) and ys[-1].q[3] < -65.0


#: A free shape with VSS1 bent beyond pi / l, the limit with both segments soft.
BEYOND_BOTH_SOFT = (121.0, -17.9)


def test_a_shape_beyond_the_both_soft_limit_does_not_jump(robot):
    """Both soft, with VSS1 bent further than pi / l allows (it was bent alone): the curvatures
    keep what they have instead of being clipped to the limit in one free step, and a motion
    may not bend them further; one that bends back is free to."""
    from twosr_mpc.model.collision import self_collision
    from twosr_mpc.model.modes import curvature_limit
    from twosr_mpc.plants.ideal import IdealPlant

    q0 = np.array([0.25, 0.25, 0.0, *BEYOND_BOTH_SOFT])
    assert self_collision(q0, robot) is None
    assert abs(q0[3]) > curvature_limit((1, 1), robot.geometry)
    plant = IdealPlant(robot)
    plant.reset(q0, (1, 1))
    assert np.array_equal(plant.make_step(Command((1, 1), np.zeros(5))).q, q0)
    for v in ([-0.02, 0, 0, 0, 0], [0.02, 0, 0, 0, 0], [0, 0.02, 0, 0, 0], [0, -0.02, 0, 0, 0]):
        plant.reset(q0, (1, 1))
        qs = np.array([plant.make_step(Command((1, 1), np.array(v, float))).q
                       for _ in range(20)])
        assert np.abs(qs[:, 3:]).max() <= np.abs(q0[3:]).max() + 1e-9, v
    assert np.abs(qs[-1, 3]) < abs(q0[3]) - 0.5  # the last command bends VSS1 back


def test_a_bend_lands_on_the_limit_with_a_consistent_pose(robot):
    """A Case-2 bend (VSS2 bent by LU1, so the body moves too) run into 2 pi / l stops on it,
    and pose and curvatures agree with a free step of the length actually used (no curvature
    clipped under a pose that moved for the whole step)."""
    from twosr_mpc.model.kinematics import get_kinematics
    from twosr_mpc.model.modes import curvature_limit
    from twosr_mpc.plants.ideal import IdealPlant

    lim = curvature_limit((0, 1), robot.geometry)
    q0 = np.array([0.25, 0.25, 0.0, 0.0, lim - 0.1])
    plant = IdealPlant(robot)
    plant.reset(q0, (0, 1))
    v = np.array([0.05, 0.0, 0.0, 0.0, 0.0])
    y = plant.make_step(Command((0, 1), v))
    assert y.q[4] == pytest.approx(lim, abs=1e-6 * lim)
    kin = get_kinematics(robot)
    free = np.asarray(kin.step(q0, (0, 1), v, plant.dt_s)).ravel()
    assert free[4] > lim  # the full step would have crossed it
    _, used, hit = kin.step_to_limit(q0, (0, 1), v, plant.dt_s, lim)
    assert hit and 0 < used < plant.dt_s
    assert np.allclose(y.q, np.asarray(kin.step(q0, (0, 1), v, used)).ravel(), atol=1e-12)


#: The warm set-point's overshoot allowed on the plant's hottest section (K).
WARM_OVERSHOOT_C = 0.5
#: How close to the warm set-point a held segment settles (K) ...
WARM_SETTLE_C = 0.3
#: ... within this time from the room temperature (s).
WARM_HOLD_S = 120.0


@pytest.mark.parametrize("seed", [2])
def test_a_segment_kept_warm_stays_solid_below_the_solidus(robot, seed):
    """``Command.warm`` on a rigid request: the heater holds the warm set-point, every section
    of the alloy stays solid (sampled robot 2, which heats faster than the nominal one), the
    request is still rigid (no heater switch, no transition timeout), and the telemetry shows
    the set-point; the soft request then melts it."""
    from twosr_mpc.config.variation import sample_robot
    from twosr_mpc.model.thermal import request_setpoints

    true = robot if seed is None else sample_robot(robot, seed)
    th = true.thermal
    plant = ThermalPlant(true)
    plant.reset(np.zeros(5))
    warm = Command((0, 0), np.zeros(5), warm=(True, False))
    hottest = -math.inf
    for _ in range(int(WARM_HOLD_S / plant.dt_s)):
        plant.make_step(warm)
        hottest = max(hottest, float(np.max(plant.thermal.section_temperature_c[0])))
        assert plant.stiffness == ("rigid", "rigid")
        assert plant.fault is None
    assert hottest < th.warm_setpoint_c + WARM_OVERSHOOT_C < th.solidus_c
    assert abs(float(plant.thermal.measured_c[0]) - th.warm_setpoint_c) < WARM_SETTLE_C
    assert plant.heater_switches == (0, 0)
    assert plant.telemetry()["setpoint_c"].tolist() == [th.warm_setpoint_c, th.rigid_setpoint_c]
    assert request_setpoints(true, (0, 0), (True, False)).tolist() == [
        th.warm_setpoint_c, th.rigid_setpoint_c]
    # a soft request wins over warm; released, the warm segment melts
    assert request_setpoints(true, (1, 0), (True, True)).tolist() == [
        th.soft_setpoint_c, th.warm_setpoint_c]
    soft = Command((1, 0), np.zeros(5), warm=(True, False))
    for _ in range(int(100.0 / plant.dt_s)):
        plant.make_step(soft)
        if plant.stiffness[0] == "soft":
            break
    assert plant.stiffness[0] == "soft"
    assert plant.heater_switches == (1, 0)


def test_a_period_at_rest_is_what_the_general_step_gives(robot, monkeypatch):
    """The plant's shortcut for wheels at rest and asked to stay so (most steps of a task)
    gives what the allocation, slip, motion and collision step give for a zero command: the
    same configuration, wheel speeds, encoder reading, allocator warm start and random
    stream (with slip, whose noise is still drawn)."""
    q0 = np.array([0.25, 0.25, 0.1, 10.0, -5.0])
    drive = Command(RIGID, np.array([0.0, 0.0, 0.02, 0.01, 0.1]))
    rest = Command(RIGID, np.zeros(5))
    plants = [ThermalPlant(robot, options=PlantOptions(slip_sigma=0.1, seed=3)) for _ in (0, 1)]
    general = plants[1]
    monkeypatch.setattr(general, "_rest", lambda: general._drive(RIGID, [2, 3, 4], np.zeros(5)))
    for p in plants:
        p.reset(q0)
        for _ in range(10):
            p.make_step(drive)
        while p._omega_motor.any():  # the motors spin down under their acceleration limit
            p.make_step(rest)
    for _ in range(20):
        y = [p.make_step(rest) for p in plants]
        a, b = plants
        assert np.array_equal(a.q, b.q)
        assert np.array_equal(np.abs(a.last_v), np.abs(b.last_v)) and not a.last_v.any()
        assert np.array_equal(a.last_omega, b.last_omega)
        assert np.array_equal(y[0].wheel_speed_rad_s, y[1].wheel_speed_rad_s)
        assert np.array_equal(a._allocator._x, b._allocator._x)
        assert np.array_equal(a._allocator._y, b._allocator._y)
        assert a._rng.bit_generator.state == b._rng.bit_generator.state
    assert not np.array_equal(plants[0].q, q0)  # it did drive first
