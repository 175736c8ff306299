"""Thermal model of the segments: calibration, phase change, cascaded PI, faults, API checks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from twosr_mpc import InputError
from twosr_mpc.analysis.margins import loop_margins
from twosr_mpc.model.thermal import (
    FAULTS,
    MELT_EPS,
    FibreThermal,
    segment_constants,
    thermistor_temperature_c,
    thermistor_voltage_v,
    transition_times,
)

DT_S = 0.02                   # the closed loop's control period
CALIBRATION_REL_TOL = 0.10    # the issue's +-10 % on the paper's 100 s and 90 s
CALIBRATION_AIM_REL = 0.01    # ... and the calibration aims much closer
MIN_GAIN_MARGIN_DB = 6.0
MIN_PHASE_MARGIN_DEG = 45.0
MAX_INNER_OVERSHOOT_PCT = 5.0
MAX_OUTER_OVERSHOOT_PCT = 30.0
MAX_TEMPERATURE_OVERSHOOT_C = 1.5   # above the soft set-point after ~100 s of saturation
SETTLE_BAND_C = 0.5                 # the held temperature ends this close to the set-point
PLATEAU_TOL_C = 1e-9                # the metal is inside the mushy range while it melts
PAPER_VOLTS = (4.9, 5.6)            # paper §II-A: heating at 0.9 A takes 4.9-5.6 V
VOLT_TOL_V = 0.15
HEAT_S = 200.0
COOL_S = 150.0
LONG_SIM_S = 300.0                  # a long run of both segments at 0.02 s steps
PREDICT_REL_TOL = 0.01              # time_to_state (coarser step) against transition_times
STILL_C = 1e-6                      # "does not rise"
STEADY_REL_TOL = 0.01               # simulated hold current against the analytic steady state


def _run(sim: FibreThermal, setpoints, duration_s: float) -> dict[str, np.ndarray]:
    """Step ``sim`` and record the public signals at every step (arrays of shape (n, 2))."""
    names = ("temperature_c", "measured_c", "melt_fraction", "heater_current_a",
             "heater_voltage_v", "heater_energy_j", "current_setpoint_a")
    rec: dict[str, list] = {name: [] for name in names}
    t = []
    sp = np.asarray(setpoints, dtype=float)
    for _ in range(round(duration_s / DT_S)):
        sim.step(sp, DT_S)
        t.append(sim.time_s)
        for name in names:
            rec[name].append(getattr(sim, name))
    out = {name: np.array(v) for name, v in rec.items()}
    out["t"] = np.array(t)
    return out


@pytest.fixture(scope="module")
def heating(robot):
    """Both segments from the ambient with the soft set-point."""
    th = robot.thermal
    return _run(FibreThermal(robot), [th.soft_setpoint_c] * 2, HEAT_S)


@pytest.fixture(scope="module")
def cooling(robot):
    """Both segments from molten at the soft set-point with the rigid set-point."""
    th = robot.thermal
    sim = FibreThermal(robot, initial_c=th.soft_setpoint_c)
    rec = _run(sim, [th.rigid_setpoint_c] * 2, COOL_S)
    rec["sim"] = sim
    return rec


# ------------------------------------------------------------------ calibration


def test_transition_times_match_the_paper(robot):
    th = robot.thermal
    times = transition_times(robot, th.ambient_c)
    assert set(times) == {"melt_s", "solidify_s"}
    for key, target in (("melt_s", th.melt_time_s), ("solidify_s", th.solidify_time_s)):
        assert times[key] == pytest.approx(target, rel=CALIBRATION_REL_TOL)
        assert times[key] == pytest.approx(target, rel=CALIBRATION_AIM_REL)


def test_transition_times_cached_and_safe_to_mutate(robot):
    first = transition_times(robot)
    first["melt_s"] = -1.0
    again = transition_times(robot)
    assert again["melt_s"] > 0.0
    assert again == transition_times(robot, 22.0)


def test_warmer_start_melts_sooner(robot):
    assert transition_times(robot, 50.0)["melt_s"] < transition_times(robot, 22.0)["melt_s"]


@pytest.mark.parametrize("start_c", [0.0, -5.0, 62.0, 70.0, math.nan, math.inf])
def test_transition_times_rejects_bad_start(robot, start_c):
    with pytest.raises(InputError, match="start_c must be"):
        transition_times(robot, start_c)


def test_segment_constants_follow_the_construction(robot):
    k = segment_constants(robot)
    annulus_m3 = math.pi / 4 * (0.007 ** 2 - 0.005 ** 2) * 0.040
    assert k.metal_volume_m3 == pytest.approx(annulus_m3)
    assert k.metal_mass_kg == pytest.approx(annulus_m3 * 7880.0)
    assert k.latent_heat_j == pytest.approx(k.metal_mass_kg * 25000.0)
    assert 0.0 < k.lead_resistance_ohm < robot.thermal.circuit_resistance_ohm


# ------------------------------------------------------------------ heating and cooling


def test_melt_fraction_monotone_and_bounded(heating):
    f = heating["melt_fraction"]
    assert np.all((f >= 0.0) & (f <= 1.0))
    assert np.all(np.diff(f, axis=0) >= 0.0)
    assert f[-1].tolist() == [1.0, 1.0]


def test_temperature_plateau_while_melting(robot, heating):
    th = robot.thermal
    f, temp = heating["melt_fraction"], heating["temperature_c"]
    melting = (f > 0.0) & (f < 1.0)
    assert melting.sum() > 0.3 * th.melt_time_s / DT_S  # the latent heat takes a long time
    assert np.all(temp[melting] >= th.solidus_c - PLATEAU_TOL_C)
    assert np.all(temp[melting] <= th.melting_point_c + PLATEAU_TOL_C)


def test_heater_within_limits(robot, heating, cooling):
    th = robot.thermal
    for rec in (heating, cooling):
        assert np.all((rec["heater_current_a"] >= 0.0)
                      & (rec["heater_current_a"] <= th.max_current_a + 1e-12))
        assert np.all((rec["heater_voltage_v"] >= 0.0)
                      & (rec["heater_voltage_v"] <= th.supply_voltage_v))
        assert np.all((rec["current_setpoint_a"] >= 0.0)
                      & (rec["current_setpoint_a"] <= th.max_current_a))
        assert np.all(np.diff(rec["heater_energy_j"], axis=0) >= 0.0)


def test_heating_voltage_matches_the_paper(robot, heating):
    # the circuit resistance is fitted to 4.9 V at the start; the rise to ~5.6 V at the end of
    # the melt comes from the copper's temperature coefficient alone
    th = robot.thermal
    saturated = heating["current_setpoint_a"][:, 0] >= th.max_current_a
    volts = heating["heater_voltage_v"][saturated, 0][10:]  # after the inner loop's rise
    assert volts.min() == pytest.approx(PAPER_VOLTS[0], abs=VOLT_TOL_V)
    assert volts.max() == pytest.approx(PAPER_VOLTS[1], abs=VOLT_TOL_V)


def test_anti_windup_small_overshoot(robot, heating):
    th = robot.thermal
    molten = heating["melt_fraction"][:, 0] >= 1.0
    saturated_s = DT_S * np.sum(heating["current_setpoint_a"][:, 0] >= th.max_current_a)
    assert saturated_s > 0.8 * th.melt_time_s  # a long saturation indeed
    after = heating["temperature_c"][molten, 0]
    assert after.max() < th.soft_setpoint_c + MAX_TEMPERATURE_OVERSHOOT_C
    assert abs(heating["temperature_c"][-1, 0] - th.soft_setpoint_c) < SETTLE_BAND_C


def test_rigid_setpoint_turns_heater_off_without_windup(robot, cooling):
    th = robot.thermal
    f = cooling["melt_fraction"]
    assert np.all(np.diff(f, axis=0) <= 0.0)
    above = cooling["measured_c"][:, 0] > th.rigid_setpoint_c
    assert np.all(cooling["heater_current_a"][above, 0] == 0.0)
    # the integrator did not wind up negative: asking for soft heats at full current at once
    sim = cooling["sim"].copy()
    sim.step([th.soft_setpoint_c] * 2, DT_S)
    assert sim.current_setpoint_a.tolist() == [th.max_current_a] * 2


def test_fully_solid_after_cooling(robot, cooling):
    assert cooling["melt_fraction"][-1].tolist() == [0.0, 0.0]
    assert cooling["sim"].stiffness == ("rigid", "rigid")


def test_segments_are_independent(robot):
    th = robot.thermal
    mixed = _run(FibreThermal(robot), [th.soft_setpoint_c, th.rigid_setpoint_c], 120.0)
    same = _run(FibreThermal(robot), [th.soft_setpoint_c, th.soft_setpoint_c], 120.0)
    np.testing.assert_array_equal(mixed["temperature_c"][:, 0], same["temperature_c"][:, 0])
    assert mixed["melt_fraction"][-1].tolist() == [1.0, 0.0]
    assert mixed["temperature_c"][-1, 1] < th.rigid_setpoint_c + SETTLE_BAND_C


# ------------------------------------------------------------------ linearised loops


@pytest.mark.parametrize("which", ["soft", "rigid"])
@pytest.mark.closed_loop
def test_loop_margins(robot, which):
    th = robot.thermal
    op_c = th.soft_setpoint_c if which == "soft" else th.rigid_setpoint_c
    m = loop_margins(robot) if which == "soft" else loop_margins(robot, op_c)
    assert m["operating_point"]["metal_c"] == op_c
    assert 0.0 < m["operating_point"]["current_a"] < th.max_current_a
    for name in ("inner", "outer"):
        loop = m[name]
        assert loop["gain_margin_db"] >= MIN_GAIN_MARGIN_DB
        assert loop["phase_margin_deg"] >= MIN_PHASE_MARGIN_DEG
        assert loop["gain_crossover_rad_s"] > 0.0
        assert 0.0 < loop["rise_time_s"] < loop["settling_time_s"]
    assert m["inner"]["overshoot_pct"] <= MAX_INNER_OVERSHOOT_PCT
    assert m["outer"]["overshoot_pct"] <= MAX_OUTER_OVERSHOOT_PCT
    # cascade: the inner loop is much faster than the outer one
    assert m["inner"]["gain_crossover_rad_s"] > 20.0 * m["outer"]["gain_crossover_rad_s"]


@pytest.mark.closed_loop
def test_simulation_settles_at_the_linearisation_point(robot, heating):
    # the held state of the simulation is the operating point the loops are designed at
    op = loop_margins(robot)["operating_point"]
    assert heating["heater_current_a"][-1, 0] == pytest.approx(op["current_a"], rel=STEADY_REL_TOL)
    assert heating["heater_voltage_v"][-1, 0] == pytest.approx(op["voltage_v"], rel=STEADY_REL_TOL)


@pytest.mark.parametrize("op_c", [20.0, 61.5, 90.0])
def test_loop_margins_rejects_bad_operating_point(robot, op_c):
    with pytest.raises(InputError, match="operating_c must be"):
        loop_margins(robot, op_c)


# ------------------------------------------------------------------ thermistor


def test_thermistor_mapping_and_inverse(robot):
    th = robot.thermal
    v = thermistor_voltage_v(robot, [0.0, 85.0, 42.5, -20.0, 120.0])
    np.testing.assert_allclose(v, [1.1, 3.3, 2.2, 1.1, 3.3])
    c = thermistor_temperature_c(robot, [1.1, 3.3, 2.2, 0.0, 5.0])
    np.testing.assert_allclose(c, [0.0, 85.0, 42.5, 0.0, 85.0])
    grid = np.linspace(th.thermistor_min_c, th.thermistor_max_c, 18)
    np.testing.assert_allclose(thermistor_temperature_c(robot, thermistor_voltage_v(robot, grid)),
                               grid)
    sim = FibreThermal(robot)
    np.testing.assert_allclose(sim.thermistor_v, 1.1 + th.ambient_c / 85.0 * 2.2)
    assert sim.sensor_fault == (False, False)


# ------------------------------------------------------------------ faults


def test_thermistor_open_is_detected_and_cuts_the_heater(robot):
    th = robot.thermal
    sim = FibreThermal(robot)
    sim.inject(0, "thermistor_open")
    rec = _run(sim, [th.soft_setpoint_c] * 2, 20.0)
    assert sim.sensor_fault == (True, False)
    assert sim.thermistor_v[0] == pytest.approx(th.thermistor_min_v)
    assert np.all(rec["heater_current_a"][:, 0] == 0.0)
    assert rec["temperature_c"][-1, 0] <= th.ambient_c + STILL_C
    assert rec["temperature_c"][-1, 1] > th.ambient_c + 10.0
    sim.clear_faults(0)
    sim.step([th.soft_setpoint_c] * 2, DT_S)
    assert sim.sensor_fault == (False, False)
    assert sim.faults == (frozenset(), frozenset())


def test_heater_open_no_current_no_rise(robot):
    th = robot.thermal
    sim = FibreThermal(robot)
    sim.inject(1, "heater_open")
    rec = _run(sim, [th.soft_setpoint_c] * 2, 60.0)
    assert np.all(rec["heater_current_a"][:, 1] == 0.0)
    assert np.all(rec["temperature_c"][:, 1] <= th.ambient_c + STILL_C)
    assert rec["heater_voltage_v"][-1, 1] == pytest.approx(th.supply_voltage_v)  # driver pins
    assert rec["temperature_c"][-1, 0] > th.ambient_c + 10.0
    assert sim.faults[1] == frozenset({"heater_open"})
    assert sim.time_to_state("soft", 1, max_s=50.0) == math.inf


def test_thermistor_stuck_freezes_the_reading(robot):
    th = robot.thermal
    sim = FibreThermal(robot)
    _run(sim, [th.soft_setpoint_c] * 2, 5.0)
    sim.inject(0, "thermistor_stuck")
    frozen = sim.measured_c[0]
    rec = _run(sim, [th.soft_setpoint_c] * 2, 20.0)
    assert np.all(rec["measured_c"][:, 0] == frozen)
    assert rec["temperature_c"][-1, 0] > frozen + 10.0
    assert rec["measured_c"][-1, 1] > frozen + 10.0
    assert sim.sensor_fault == (False, False)  # in range: only a plausibility check finds it


@pytest.mark.parametrize(("segment", "fault", "message"), [
    (0, "heater_short", "unknown fault"),
    (2, "heater_open", "segment must be 0"),
    (-1, "heater_open", "segment must be 0"),
    (True, "heater_open", "segment must be 0"),
    (0.0, "heater_open", "segment must be 0"),
])
def test_inject_rejects_bad_input(robot, segment, fault, message):
    with pytest.raises(InputError, match=message):
        FibreThermal(robot).inject(segment, fault)


def test_all_faults_accepted(robot):
    sim = FibreThermal(robot)
    for fault in FAULTS:
        sim.inject(0, fault)
    assert sim.faults[0] == frozenset(FAULTS)


# ------------------------------------------------------------------ prediction and copies


def test_time_to_state_warm_segment_remelts_sooner(robot):
    sim = FibreThermal(robot, initial_c=[50.0, robot.thermal.ambient_c])
    before = sim.heater_energy_j.copy(), sim.temperature_c.copy(), sim.time_s
    warm, cold = sim.time_to_state("soft", 0), sim.time_to_state("soft", 1)
    assert 0.0 < warm < cold
    assert cold == pytest.approx(transition_times(robot)["melt_s"], rel=PREDICT_REL_TOL)
    assert warm == pytest.approx(transition_times(robot, 50.0)["melt_s"], rel=PREDICT_REL_TOL)
    after = sim.heater_energy_j, sim.temperature_c, sim.time_s
    np.testing.assert_array_equal(before[0], after[0])  # the prediction ran on a copy
    np.testing.assert_array_equal(before[1], after[1])
    assert before[2] == after[2]
    assert sim.time_to_state("rigid", 0) == 0.0


def test_time_to_state_rigid_from_molten(robot):
    sim = FibreThermal(robot, initial_c=robot.thermal.soft_setpoint_c)
    assert sim.stiffness == ("soft", "soft")
    assert sim.time_to_state("soft", 1) == 0.0
    assert sim.time_to_state("rigid", 1) == pytest.approx(
        transition_times(robot)["solidify_s"], rel=PREDICT_REL_TOL)


def test_copy_is_independent(robot):
    sim = FibreThermal(robot)
    twin = sim.copy()
    twin.step([65.0, 65.0], 1.0)
    twin.inject(0, "heater_open")
    assert sim.time_s == 0.0 and twin.time_s == 1.0
    assert sim.heater_energy_j.tolist() == [0.0, 0.0]
    assert sim.faults == (frozenset(), frozenset())


def test_stiffness_states(robot):
    th = robot.thermal
    sim = FibreThermal(robot, initial_c=[th.ambient_c, th.soft_setpoint_c])
    assert sim.stiffness == ("rigid", "soft")
    mid = FibreThermal(robot, initial_melt=[0.5, 1.0])
    assert mid.stiffness == ("transitioning", "soft")
    np.testing.assert_allclose(mid.temperature_c, [th.solidus_c + 0.5, th.melting_point_c])
    np.testing.assert_allclose(mid.melt_fraction, [0.5, 1.0])
    edge = FibreThermal(robot, initial_melt=[MELT_EPS / 2, 1.0 - MELT_EPS / 2])
    assert edge.stiffness == ("rigid", "soft")


def test_properties_are_copies(robot):
    sim = FibreThermal(robot)
    sim.temperature_c[0] = 99.0
    sim.measured_c[0] = 99.0
    sim.heater_current_a[0] = 99.0
    assert sim.temperature_c[0] == pytest.approx(robot.thermal.ambient_c)
    assert sim.measured_c[0] == pytest.approx(robot.thermal.ambient_c)
    assert sim.heater_current_a[0] == 0.0


# ------------------------------------------------------------------ long run
# (its wall time is measured by benchmarks/thermal_speed.py, not here)


def test_300_s_of_both_segments_advance_the_clock(robot):
    sim = FibreThermal(robot)
    sp = np.array([robot.thermal.soft_setpoint_c, robot.thermal.rigid_setpoint_c])
    for _ in range(round(LONG_SIM_S / DT_S)):
        sim.step(sp, DT_S)
    assert sim.time_s == pytest.approx(LONG_SIM_S)


def test_step_size_barely_matters(robot):
    # a 1 s step (20 substeps) lands where 50 steps of 0.02 s do
    th = robot.thermal
    fine, coarse = FibreThermal(robot), FibreThermal(robot)
    for _ in range(60):
        coarse.step([th.soft_setpoint_c] * 2, 1.0)
    _run(fine, [th.soft_setpoint_c] * 2, 60.0)
    np.testing.assert_allclose(coarse.temperature_c, fine.temperature_c, atol=0.05)


# ------------------------------------------------------------------ invalid input


@pytest.mark.parametrize(("setpoints", "message"), [
    ([65.0, 65.0, 65.0], r"shape \(2,\)"),
    (65.0, r"shape \(2,\)"),
    ([[65.0, 65.0]], r"shape \(2,\)"),
    ([math.nan, 65.0], "must be finite"),
    ([65.0, math.inf], "must be finite"),
    ([65.0, 120.0], "within the thermistor range"),
    ([-5.0, 25.0], "within the thermistor range"),
    (["hot", "cold"], "setpoints_c must be numbers"),
    (None, r"shape \(2,\)"),
])
def test_step_rejects_bad_setpoints(robot, setpoints, message):
    with pytest.raises(InputError, match=message):
        FibreThermal(robot).step(setpoints, DT_S)


@pytest.mark.parametrize("dt_s", [0.0, -0.02, math.nan, math.inf, "0.02", None, True])
def test_step_rejects_bad_dt(robot, dt_s):
    with pytest.raises(InputError, match="dt_s must be"):
        FibreThermal(robot).step([65.0, 65.0], dt_s)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"initial_c": [20.0, 30.0, 40.0]}, "initial_c must be a number or 2 numbers"),
    ({"initial_c": [math.nan, 22.0]}, "initial_c must be finite"),
    ({"initial_c": 100.0}, "within the thermistor range"),
    ({"initial_melt": [1.5, 0.0]}, r"within \[0, 1\]"),
    ({"initial_c": 22.0, "initial_melt": 1.0}, "disagrees with initial_c"),
    ({"initial_c": 65.0, "initial_melt": 0.0}, "disagrees with initial_c"),
])
def test_init_rejects_bad_state(robot, kwargs, message):
    with pytest.raises(InputError, match=message):
        FibreThermal(robot, **kwargs)


@pytest.mark.parametrize(("args", "message"), [
    (("liquid", 0), "target must be"),
    (("soft", 2), "segment must be 0"),
    (("soft", 0, 0.0), "max_s must be"),
    (("soft", 0, 10.0, -1.0), "dt_s must be"),
])
def test_time_to_state_rejects_bad_input(robot, args, message):
    with pytest.raises(InputError, match=message):
        FibreThermal(robot).time_to_state(*args)


def test_other_robot_is_recalibrated_not_cached(robot):
    # a lossier segment solidifies faster: the cache is per robot
    th = robot.thermal
    lossy = dataclasses.replace(robot, thermal=dataclasses.replace(
        th, metal_ambient_conductance_w_k=2 * th.metal_ambient_conductance_w_k))
    assert transition_times(lossy)["solidify_s"] < 0.75 * transition_times(robot)["solidify_s"]
