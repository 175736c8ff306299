"""The thermal estimator: the CasADi segment model (twosr_mpc.model.thermal_sym) and the adaptive
EKF (twosr_mpc.estimators.thermal) against FibreThermal as the truth.

The truth is FibreThermal driven by its own cascaded PI at the board's 0.02 s period: both
segments heated at the soft set-point until fully molten and HOLD_S more, then cooled at the
rigid one until fully solid and HOLD_S more (the switches follow the truth, so one truth run per
robot serves every seed). Its thermistor readings go through the ADC (twosr_mpc.model.sensors)
with seeded Gaussian noise of the robot file's sigma, drawn afresh for each seed. The filter,
built with the NOMINAL robot (the controller's model), runs every FILTER_EVERY board periods
(0.1 s, a coarse step where the test allows) on the RMS current over its step and the latest
reading; each segment is an independent sample. Tolerances are the constants below, with what
was measured when they were set.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
from scipy.stats import chi2

from twosr_mpc import InputError, load_robot
from twosr_mpc.config.params import Robot
from twosr_mpc.estimators.thermal import (
    STATE_NAMES,
    ThermalBelief,
    ThermalEKF,
    ThermalEKFOptions,
)
from twosr_mpc.model.sensors import adc_counts
from twosr_mpc.model.thermal import FibreThermal, segment_constants
from twosr_mpc.model.thermal_sym import (
    NP,
    NX,
    bind,
    metal_temperature_c,
    smoothing_error_c,
    substeps_for,
    thermal_sym,
)

ROBOT = load_robot()
K = segment_constants(ROBOT)
H_LIQ = K.liquid_enthalpy_j

DT_S = 0.02                 # the board's control period (the truth's PI)
FILTER_EVERY = 5            # the filter runs every 5 periods (0.1 s) against the truth
HOLD_S = 10.0               # the truth holds each state this long before switching
MAX_PHASE_S = 400.0         # a phase that lasts longer has failed
SEEDS = (0, 1, 2, 3, 4)     # the nominal runs: 10 independent segments for the NEES

# finite differences of the CasADi step
FD_STEP = 1e-6              # relative to max(1, |value|)
FD_RTOL = 1e-5              # central differences of a smooth step: ~1e-8 seen
FD_ATOL = 1e-7
# the CasADi model fed FibreThermal's current at 0.02 s (one substep each): what remains is the
# smoothing of the kinks (0.0079 K); measured over the nominal truth run (211 s, heat and cool):
# H 3e-4 J, T_c 0.003 K, T_s 0.0003 K
AGREE_H_J = 0.005
AGREE_COIL_C = 0.02
AGREE_SENSOR_C = 0.005
# NEES of the enthalpy, averaged over the samples at each filter step, against the two-sided
# 99 % chi-square band of that average. The filter is deliberately cautious on the melting
# plateau (latent_sigma, map_sigma_c: the model's linear mushy range stands for a flat eutectic
# plateau), where the average falls below the band: there it must only not be above it.
# Measured (10 samples, band [0.22, 2.52]): no step above the band; off the plateau 95 % of the
# steps inside, mean 0.72; on it mean 0.21 (35 % inside); overall mean 0.37.
NEES_BAND_P = 0.99
NEES_MAX_ABOVE = 0.01       # share of all steps above the band (overconfident)
NEES_MIN_INSIDE_OFF_PLATEAU = 0.9  # share of the steps off the plateau inside the band
PLATEAU_GROWTH = 10.0       # sigma_H mid-plateau over sigma_H before the solidus: 5.3 / 0.073 J
# decisions: "soft" never before the truth is fully molten, "rigid" never before it is fully
# solid, and each within this lag of the truth; measured over the truths here: soft 0.7-1.3 s,
# rigid 0.8-1.7 s (at the filter's 0.1 s steps; 0.6-0.9 s and 0.7-1.1 s at 0.02 s)
MAX_SOFT_LAG_S = 3.0
MAX_RIGID_LAG_S = 3.0
# adapted parameters at the end of a run; measured: |T_a error| <= 0.04 K, |p error| <= 0.02,
# |g error| <= 0.017
AMBIENT_TOL_C = 0.3
POWER_TOL = 0.05
LOSS_TOL = 0.05
# remaining melt time predicted when the truth is half molten, against the truth's; where the
# mismatch is one the filter adapts (room, coil, loss), and for the latent heat, which it does
# not (a flat plateau cannot tell it): there the error is about the latent heat's over the
# remaining half. Measured: -2.3 % nominal, -0.3 % room 17.6 C, +2.3 % coil x0.8, -3.1 % loss
# x1.2, +11.7 % room 35 C (an enthalpy error of 1.1 sigma_H on the plateau), +4.4 % room 15 C;
# -17.2 % latent x1.2
PREDICT_REL_TOL = 0.15
LATENT_PREDICT_REL_TOL = 0.25


def _robot(**changes: float) -> Robot:
    th = ROBOT.thermal
    new = {}
    for key, value in changes.items():
        if key == "coil_scale":
            new["coil_resistance_ohm"] = th.coil_resistance_ohm * value
            new["circuit_resistance_ohm"] = (th.circuit_resistance_ohm
                                             - th.coil_resistance_ohm * (1.0 - value))
        elif key == "loss_scale":
            new["metal_ambient_conductance_w_k"] = th.metal_ambient_conductance_w_k * value
        elif key == "latent_scale":
            new["metal_latent_heat_j_kg"] = th.metal_latent_heat_j_kg * value
        else:
            new[key] = value
    return dataclasses.replace(ROBOT, thermal=dataclasses.replace(th, **new))


#: The perturbed truths: (robot changes, true power scale, true loss scale).
TRUTHS = {
    "nominal": ({}, 1.0, 1.0),
    "room 17.6 C": ({"ambient_c": 17.6}, 1.0, 1.0),
    "coil x0.8": ({"coil_scale": 0.8}, 0.8, 1.0),
    "loss x1.2": ({"loss_scale": 1.2}, 1.0, 1.2),
    "latent x1.2": ({"latent_scale": 1.2}, 1.0, 1.0),
    "room 35 C": ({"ambient_c": 35.0}, 1.0, 1.0),
    "room 15 C": ({"ambient_c": 15.0}, 1.0, 1.0),
}


def _enthalpy(robot: Robot, melt: np.ndarray, temperature_c: np.ndarray) -> np.ndarray:
    """The metal enthalpy from FibreThermal's public melt fraction and temperature (the exact
    inverse of its map)."""
    th, k = robot.thermal, segment_constants(robot)
    c_m, hl = k.metal_heat_capacity_j_k, k.liquid_enthalpy_j
    return np.where(melt <= 0.0, c_m * (temperature_c - th.solidus_c),
                    np.where(melt >= 1.0, hl + c_m * (temperature_c - th.melting_point_c),
                             melt * hl))


@functools.cache
def _truth(name: str) -> dict:
    """The truth's run: the current at every board period (``current``, shape (n + 1, 2), from
    time 0), the rest after every FILTER_EVERY-th period (shape (m, 2); ``measured`` also at
    time 0, shape (m + 1, 2))."""
    truth = _robot(**TRUTHS[name][0])
    th = truth.thermal
    sim = FibreThermal(truth)
    current = [sim.heater_current_a]
    keys = ("measured", "melt", "temp", "coil", "stiffness", "t", "phase")
    rec: dict[str, list] = {k: [] for k in keys}
    rec["measured"].append(sim.measured_c)
    for phase, target, sp_c in ((0, "soft", th.soft_setpoint_c),
                                (1, "rigid", th.rigid_setpoint_c)):
        sp = np.full(2, sp_c)
        until, start = math.inf, sim.time_s
        while sim.time_s < until:
            assert sim.time_s - start < MAX_PHASE_S, f"{name}: never {target}"
            for _ in range(FILTER_EVERY):
                sim.step(sp, DT_S)
                current.append(sim.heater_current_a)
            for key, value in zip(keys, (sim.measured_c, sim.melt_fraction, sim.temperature_c,
                                         sim.coil_temperature_c, sim.stiffness, sim.time_s,
                                         phase), strict=True):
                rec[key].append(value)
            if until == math.inf and sim.stiffness == (target, target):
                until = sim.time_s + HOLD_S
    out = {k: np.array(v) for k, v in rec.items()}
    out["current"] = np.array(current)
    out["h"] = _enthalpy(truth, out["melt"], out["temp"])
    out["robot"] = truth
    return out


@functools.cache
def _filter_run(name: str, seed: int) -> dict:
    """The filter on the truth's record, with fresh noise: after each FILTER_EVERY periods the
    RMS current over them and the reading; the predictor asked once, when the truth is half
    molten."""
    tr = _truth(name)
    truth = tr["robot"]
    rng = np.random.default_rng(seed)
    m = len(tr["t"])
    counts = adc_counts(truth, tr["measured"], truth.thermal.thermistor_noise_v
                        * rng.standard_normal(tr["measured"].shape))
    rms = np.sqrt((tr["current"][1:] ** 2).reshape(m, FILTER_EVERY, 2).mean(axis=1))
    ekf = ThermalEKF(ROBOT)
    ekf.reset(counts[0])
    hl_true = segment_constants(truth).liquid_enthalpy_j
    t_soft = tr["t"][np.argmax(tr["stiffness"][:, 0] == "soft")]
    keys = ("h", "sigma", "belief", "ambient", "power", "loss")
    rec: dict[str, list] = {k: [] for k in keys}
    prediction = None
    for i in range(m):
        b = ekf.update(DT_S * FILTER_EVERY, rms[i], counts[i + 1])
        for key, value in zip(keys, (b.enthalpy_j, b.enthalpy_sigma_j, b.stiffness,
                                     b.ambient_c, b.power_scale, b.loss_scale), strict=True):
            rec[key].append(value)
        if prediction is None and tr["h"][i, 0] >= 0.5 * hl_true:
            prediction = (ekf.predictor(0).time_to_state("soft", 0), t_soft - tr["t"][i])
    out = {k: np.array(v) for k, v in rec.items()}
    for key in ("t", "phase", "h", "stiffness"):
        out["true_" + key] = tr[key]
    out["prediction"] = prediction
    return out


# ------------------------------------------------------------------ the CasADi model


def _points():
    """(x, theta, current, dt, spread) on each side of and at both kinks, solid to molten."""
    th = ROBOT.thermal
    out = []
    for h, spread in ((-60.0, 0.0), (-0.02, 0.0), (0.0, 0.0), (0.03, 0.0), (75.0, 0.0),
                      (H_LIQ - 0.01, 0.0), (H_LIQ + 0.05, 0.0), (H_LIQ + 8.0, 0.0), (1.0, 6.0),
                      (H_LIQ - 2.0, 4.0)):
        t_m = float(metal_temperature_c(ROBOT, h))
        x = np.array([h, t_m + 3.0, t_m - 1.0, t_m - 0.5])
        out.append((x, np.array([th.ambient_c + 1.5, 1.1, 0.9]), 0.9, 0.1, spread))
    return out


@pytest.mark.parametrize("point", _points(), ids=lambda p: f"H={p[0][0]:.2f},spread={p[4]}")
def test_jacobians_match_finite_differences(point):
    x, theta, cur, dt, spread = point
    sym = thermal_sym(ROBOT, substeps_for(ROBOT, dt))

    def f(xx, tt):
        return np.asarray(sym.step(xx, tt, cur, dt, spread)).ravel()

    a = np.asarray(sym.jac_x(x, theta, cur, dt, spread))
    b = np.asarray(sym.jac_theta(x, theta, cur, dt, spread))
    for jac, base, other, first in ((a, x, theta, True), (b, theta, x, False)):
        fd = np.zeros_like(jac)
        for i in range(base.size):
            step = FD_STEP * max(1.0, abs(base[i]))
            up, dn = base.copy(), base.copy()
            up[i] += step
            dn[i] -= step
            fu = f(up, other) if first else f(other, up)
            fl = f(dn, other) if first else f(other, dn)
            fd[:, i] = (fu - fl) / (2.0 * step)
        np.testing.assert_allclose(jac, fd, rtol=FD_RTOL, atol=FD_ATOL)
    # the packed Functions return the same, for one segment and for two
    packed = np.asarray(sym.linearised(np.r_[x, theta], cur, dt, spread)).ravel()
    np.testing.assert_allclose(packed, np.r_[f(x, theta), a.ravel(order="F"),
                                             b.ravel(order="F")], rtol=1e-12, atol=1e-12)
    both = np.asarray(sym.linearised2(np.c_[np.r_[x, theta], np.r_[x, theta]],
                                      np.array([[cur, cur]]), dt, np.array([[spread, spread]])))
    np.testing.assert_allclose(both, np.c_[packed, packed], rtol=1e-12, atol=1e-12)


def test_smooth_map_error_is_the_stated_one():
    sym = thermal_sym(ROBOT)
    h = np.r_[np.linspace(-40.0, H_LIQ + 40.0, 4001), 0.0, H_LIQ]
    smooth = np.asarray(sym.metal_temperature(h[None, :], 0.0)).ravel()
    err = smooth - metal_temperature_c(ROBOT, h)
    bound = smoothing_error_c(ROBOT)
    assert np.max(np.abs(err)) <= bound * (1.0 + 1e-9)
    assert err[-2] == pytest.approx(-bound, rel=1e-6)      # below the exact map at the solidus
    assert err[-1] == pytest.approx(bound, rel=1e-6)       # above it at the liquidus
    far = (np.abs(h) > 1.0) & (np.abs(h - H_LIQ) > 1.0)
    assert np.max(np.abs(err[far])) < 1e-9
    assert bound < 0.01                                    # a quarter of an ADC count


def test_model_agrees_with_fibre_thermal_fed_its_current():
    """The CasADi step (through a bound buffer, as the filter calls it) fed the truth's current
    at every board period, from the truth's initial state, follows the truth's run (compared
    where it was recorded, every FILTER_EVERY periods)."""
    tr = _truth("nominal")
    sym = thermal_sym(ROBOT, substeps_for(ROBOT, DT_S))
    worst = np.zeros(3)
    for j in (0, 1):
        t0 = tr["measured"][0, j]
        x = np.array([K.metal_heat_capacity_j_k * (t0 - ROBOT.thermal.solidus_c), t0, t0, t0])
        theta = np.array([ROBOT.thermal.ambient_c, 1.0, 1.0])
        cur, dt, spread, nxt = np.zeros(1), np.array([DT_S]), np.zeros(1), np.zeros(NX)
        step = bind(sym.step, [x, theta, cur, dt, spread], [nxt])
        mine = []
        for i, c in enumerate(tr["current"][1:, j]):
            cur[0] = c
            step()
            x[:] = nxt
            if (i + 1) % FILTER_EVERY == 0:            # where the truth was recorded
                mine.append(x[[0, 1, 3]].copy())
        truth = np.c_[tr["h"][:, j], tr["coil"][:, j], tr["measured"][1:, j]]
        worst = np.maximum(worst, np.max(np.abs(np.array(mine) - truth), axis=0))
    assert np.any(tr["melt"] >= 1.0) and tr["stiffness"][-1].tolist() == ["rigid", "rigid"]
    assert len(tr["current"]) == FILTER_EVERY * len(tr["t"]) + 1
    assert 0.0 < worst[0] <= AGREE_H_J, worst
    assert worst[1] <= AGREE_COIL_C, worst
    assert worst[2] <= AGREE_SENSOR_C, worst


def test_thermal_sym_refuses_bad_arguments():
    with pytest.raises(InputError, match="n_substeps"):
        thermal_sym(ROBOT, 0)
    with pytest.raises(InputError, match="dt_s must be a finite number"):
        substeps_for(ROBOT, float("nan"))
    with pytest.raises(InputError, match="dt_s must be a finite number"):
        substeps_for(ROBOT, -0.1)
    with pytest.raises(InputError, match="more than"):
        substeps_for(ROBOT, 1e4)
    sym = thermal_sym(ROBOT)
    with pytest.raises(InputError, match="takes 5 inputs"):
        bind(sym.step, [np.zeros(4)], [np.zeros(4)])
    with pytest.raises(InputError, match="float64 numpy array of 3"):
        bind(sym.step, [np.zeros(4), np.zeros(2), np.zeros(1), np.zeros(1), np.zeros(1)],
             [np.zeros(4)])
    with pytest.raises(InputError, match="not dense"):
        bind(sym.jac_x, [np.zeros(4), np.zeros(3), np.zeros(1), np.zeros(1), np.zeros(1)],
             [np.zeros(16)])


# ------------------------------------------------------------------ the filter's algebra


def test_filter_step_is_the_textbook_ekf():
    """One update against a plain numpy EKF (Jacobians from thermal_sym, Joseph form)."""
    ekf = ThermalEKF(ROBOT)
    counts0 = adc_counts(ROBOT, [22.0, 30.0])
    ekf.reset(counts0)
    z0, p0 = ekf.mean, ekf.covariance
    cur, dt, counts = np.array([0.9, 0.3]), 0.04, counts0 + np.array([5, -3])
    ekf.update(dt, cur, counts)
    sym = thermal_sym(ROBOT, substeps_for(ROBOT, dt))
    th, o = ROBOT.thermal, ekf.options
    lsb = th.adc_reference_v / (1 << th.adc_bits)
    b = (th.thermistor_max_v - th.thermistor_min_v) / (th.thermistor_max_c
                                                       - th.thermistor_min_c) / lsb
    for j in (0, 1):
        z, p = z0[j], p0[j]
        spread = math.sqrt(p[0, 0])
        args = (z[:NX], z[NX:], cur[j], dt, spread)
        f = np.eye(NX + NP)
        f[:NX, :NX] = np.asarray(sym.jac_x(*args))
        f[:NX, NX:] = np.asarray(sym.jac_theta(*args))
        zp = np.r_[np.asarray(sym.step(*args)).ravel(), z[NX:]]
        q = np.array([o.enthalpy_noise_j2_s, o.coil_noise_k2_s, o.rod_noise_k2_s,
                      o.sensor_noise_k2_s, o.ambient_noise_k2_s, o.power_noise_1_s,
                      o.loss_noise_1_s]) * dt
        pp = f @ p @ f.T + np.diag(q)          # solid throughout: no latent inflation
        h = np.zeros(NX + NP)
        h[3] = b
        r = (th.thermistor_noise_v / lsb) ** 2 + 1.0 / 12.0  # solid: no map inflation
        y_pred = (th.thermistor_min_v + (zp[3] - th.thermistor_min_c) * b * lsb) / lsb - 0.5
        s = h @ pp @ h + r
        k = pp @ h / s
        a = np.eye(NX + NP) - np.outer(k, h)
        np.testing.assert_allclose(ekf.mean[j], zp + k * (counts[j] - y_pred), rtol=1e-10,
                                   atol=1e-10)
        np.testing.assert_allclose(ekf.covariance[j], a @ pp @ a.T + r * np.outer(k, k),
                                   rtol=1e-9, atol=1e-14)


def test_reset_reads_the_room_and_starts_rigid():
    ekf = ThermalEKF(ROBOT)
    b = ekf.reset(adc_counts(ROBOT, [18.0, 31.0]))
    assert isinstance(b, ThermalBelief) and b.stiffness == ("rigid", "rigid")
    lsb_c = 85.0 / 2.2 * ROBOT.thermal.adc_reference_v / (1 << ROBOT.thermal.adc_bits)
    np.testing.assert_allclose(b.ambient_c, [18.0, 31.0], atol=lsb_c)
    np.testing.assert_allclose(b.temperature_c, b.ambient_c, atol=1e-9)
    np.testing.assert_allclose(b.power_scale, 1.0)
    np.testing.assert_allclose(b.loss_scale, 1.0)
    for name in ("melt_fraction", "melt_sigma", "enthalpy_j", "enthalpy_sigma_j", "sensor_c",
                 "ambient_sigma_c", "rejected"):
        assert getattr(b, name).shape == (2,), name
    assert ekf.mean.shape == (2, len(STATE_NAMES)) and ekf.covariance.shape == (2, 7, 7)
    np.testing.assert_allclose(ekf.covariance, np.transpose(ekf.covariance, (0, 2, 1)))


# ------------------------------------------------------------------ against the truth


def test_nees_of_the_enthalpy_stays_in_the_chi_square_band():
    runs = [_filter_run("nominal", s) for s in SEEDS]
    # (samples, steps): each segment of each seed
    err = np.concatenate([((r["h"] - r["true_h"]) / r["sigma"]).T for r in runs])
    nees = (err ** 2).mean(axis=0)
    m = err.shape[0]
    lo, hi = chi2.ppf((1 - NEES_BAND_P) / 2, m) / m, chi2.ppf((1 + NEES_BAND_P) / 2, m) / m
    h_true = runs[0]["true_h"]
    plateau = np.any((h_true > 0.0) & (h_true < H_LIQ), axis=1)
    inside = (nees >= lo) & (nees <= hi)
    assert np.mean(nees > hi) <= NEES_MAX_ABOVE, (np.mean(nees > hi), hi)
    assert np.mean(inside[~plateau]) >= NEES_MIN_INSIDE_OFF_PLATEAU, (
        np.mean(inside[~plateau]), nees[~plateau].mean())
    assert lo <= nees.mean() <= hi


def test_uncertainty_grows_on_the_plateau():
    r = _filter_run("nominal", SEEDS[0])
    heating = r["true_phase"] == 0
    for j in (0, 1):
        h_true, sigma = r["true_h"][heating, j], r["sigma"][heating, j]
        before = sigma[np.flatnonzero(h_true < 0.0)[-1]]
        mid = sigma[np.flatnonzero(h_true >= 0.5 * H_LIQ)[0]]
        assert mid >= PLATEAU_GROWTH * before, (j, before, mid)


def _lags(r: dict) -> list[tuple[int, str, float]]:
    """(segment, target, lag of the filter's first decision after the truth's) of a run."""
    out = []
    for j in (0, 1):
        for phase, target in ((0, "soft"), (1, "rigid")):
            sel = r["true_phase"] == phase
            t, truth, said = r["true_t"][sel], r["true_stiffness"][sel, j], (
                r["belief"][sel, j] == target)
            assert said.any(), f"segment {j}: never {target}"
            # every step at which the filter says so, the truth is so
            assert np.all(truth[said] == target), f"segment {j}: {target} too early"
            out.append((j, target, float(t[np.argmax(said)] - t[np.argmax(truth == target)])))
        # while heating the filter never says rigid once the truth has started to melt
        heat = r["true_phase"] == 0
        assert not np.any((r["belief"][heat, j] == "rigid")
                          & (r["true_stiffness"][heat, j] != "rigid"))
    return out


@pytest.mark.parametrize("name", list(TRUTHS))
def test_decisions_never_come_early_and_come(name):
    seeds = SEEDS if name == "nominal" else SEEDS[:1]
    for seed in seeds:
        for j, target, lag in _lags(_filter_run(name, seed)):
            limit = MAX_SOFT_LAG_S if target == "soft" else MAX_RIGID_LAG_S
            assert 0.0 <= lag <= limit, (name, seed, j, target, lag)


@pytest.mark.parametrize("name", list(TRUTHS))
def test_adapted_parameters_converge(name):
    changes, p_true, g_true = TRUTHS[name]
    r = _filter_run(name, SEEDS[0])
    room = changes.get("ambient_c", ROBOT.thermal.ambient_c)
    np.testing.assert_allclose(r["ambient"][-1], room, atol=AMBIENT_TOL_C)
    np.testing.assert_allclose(r["power"][-1], p_true, atol=POWER_TOL)
    np.testing.assert_allclose(r["loss"][-1], g_true, atol=LOSS_TOL)


@pytest.mark.parametrize("name", list(TRUTHS))
def test_predictor_remaining_melt_time(name):
    predicted, true = _filter_run(name, SEEDS[0])["prediction"]
    tol = LATENT_PREDICT_REL_TOL if "latent" in name else PREDICT_REL_TOL
    assert abs(predicted - true) <= tol * true, (name, predicted, true)


def test_predictor_is_the_adapted_robot_at_the_estimate():
    ekf = ThermalEKF(ROBOT)
    ekf.reset(adc_counts(ROBOT, [20.0, 24.0]))
    sim = ekf.predictor()
    th = sim.robot.thermal
    z = ekf.mean
    assert th.ambient_c == pytest.approx(z[:, 4].mean())
    assert th.coil_resistance_ohm == pytest.approx(ROBOT.thermal.coil_resistance_ohm)
    assert th.circuit_resistance_ohm == pytest.approx(ROBOT.thermal.circuit_resistance_ohm)
    np.testing.assert_allclose(sim.temperature_c, metal_temperature_c(ROBOT, z[:, 0]))
    np.testing.assert_allclose(sim.coil_temperature_c, z[:, 1])
    np.testing.assert_allclose(sim.measured_c, z[:, 3])
    assert sim.time_s == 0.0 and np.all(sim.heater_current_a == 0.0)
    assert sim.stiffness == ("rigid", "rigid")
    one = ekf.predictor(1).robot.thermal
    assert one.ambient_c == pytest.approx(z[1, 4])
    with pytest.raises(InputError, match="segment must be 0"):
        ekf.predictor(2)


def test_from_state_reproduces_a_model():
    """FibreThermal.from_state at a model's thermal state (its controller idle) steps alike."""
    a = FibreThermal(ROBOT, initial_c=[30.0, 61.5])
    h = _enthalpy(ROBOT, a.melt_fraction, a.temperature_c)
    b = FibreThermal.from_state(ROBOT, h, a.coil_temperature_c, a.temperature_c, a.measured_c)
    for _ in range(200):
        a.step([65.0, 25.0], DT_S)
        b.step([65.0, 25.0], DT_S)
    np.testing.assert_allclose(b.temperature_c, a.temperature_c, atol=1e-9)
    np.testing.assert_allclose(b.melt_fraction, a.melt_fraction, atol=1e-12)
    with pytest.raises(InputError, match="enthalpy_j must be finite"):
        FibreThermal.from_state(ROBOT, [np.nan, 0.0], 22.0, 22.0, 22.0)
    with pytest.raises(InputError, match="rod_c must be a number or 2 numbers"):
        FibreThermal.from_state(ROBOT, 0.0, 22.0, [1.0, 2.0, 3.0], 22.0)


# ------------------------------------------------------------------ gate and range


def _settled_filter() -> tuple[ThermalEKF, np.ndarray]:
    ekf = ThermalEKF(ROBOT)
    counts = adc_counts(ROBOT, [22.0, 22.0])
    ekf.reset(counts)
    for _ in range(50):
        ekf.update(DT_S, np.zeros(2), counts)
    return ekf, counts


def test_gate_rejects_a_spike_and_counts_it():
    ekf, counts = _settled_filter()
    before = ekf.mean
    b = ekf.update(DT_S, np.zeros(2), counts + np.array([400, 0]))
    assert b.rejected.tolist() == [1, 0]
    assert abs(b.sensor_c[0] - before[0, 3]) < 0.01
    b = ekf.update(DT_S, np.zeros(2), counts)
    assert b.rejected.tolist() == [1, 0]


def test_a_persistent_jump_is_taken_after_max_rejections():
    ekf, counts = _settled_filter()
    jump = counts + np.array([0, 200])             # ~6 K: the model, not a spike
    for _ in range(ekf.options.max_rejections):
        b = ekf.update(DT_S, np.zeros(2), jump)
    assert b.rejected.tolist() == [0, ekf.options.max_rejections]
    b = ekf.update(DT_S, np.zeros(2), jump)
    assert b.rejected.tolist() == [0, ekf.options.max_rejections]
    assert b.sensor_c[1] > 22.0 + 1.0               # the reading was taken


def test_a_reading_at_the_end_of_the_range_is_skipped():
    ekf, counts = _settled_filter()
    rail = adc_counts(ROBOT, [ROBOT.thermal.thermistor_min_c - 5.0] * 2)
    b = ekf.update(DT_S, np.zeros(2), np.array([rail[0], counts[1]]))
    assert b.rejected.tolist() == [1, 0]
    assert np.all(np.isfinite(b.enthalpy_j))


# ------------------------------------------------------------------ errors


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"z": 0.0}, "z must be a finite number > 0"),
    ({"gate_sigma": float("nan")}, "gate_sigma must be a finite number"),
    ({"enthalpy_noise_j2_s": -1.0}, "enthalpy_noise_j2_s must be a finite number >= 0"),
    ({"latent_sigma": float("inf")}, "latent_sigma must be a finite number"),
    ({"initial_power_sigma": 0.0}, "initial_power_sigma must be a finite number > 0"),
    ({"max_rejections": 0}, "max_rejections must be an integer >= 1"),
    ({"max_rejections": 2.5}, "max_rejections must be an integer"),
    ({"map_sigma_c": "0.1"}, "map_sigma_c must be a finite number"),
])
def test_bad_options(kwargs, match):
    with pytest.raises(InputError, match=match):
        ThermalEKFOptions(**kwargs)


def test_bad_inputs():
    with pytest.raises(InputError, match="options must be ThermalEKFOptions"):
        ThermalEKF(ROBOT, options={"z": 3.0})
    ekf = ThermalEKF(ROBOT)
    counts = adc_counts(ROBOT, [22.0, 22.0])
    with pytest.raises(InputError, match="call reset"):
        ekf.update(DT_S, np.zeros(2), counts)
    with pytest.raises(InputError, match="call reset"):
        ekf.predictor()
    with pytest.raises(InputError, match=r"counts0 must have shape \(2,\)"):
        ekf.reset([1800.0])
    with pytest.raises(InputError, match="counts0 must be finite"):
        ekf.reset([1800.0, float("nan")])
    with pytest.raises(InputError, match="counts0 must be ADC counts within"):
        ekf.reset([1800.0, 5000.0])
    with pytest.raises(InputError, match="not below the solidus"):
        ekf.reset(adc_counts(ROBOT, [22.0, 63.0]))
    with pytest.raises(InputError, match="at an end of the thermistor range"):
        ekf.reset(adc_counts(ROBOT, [-3.0, 22.0]))
    with pytest.raises(InputError, match="counts0 must be numbers"):
        ekf.reset(["a", "b"])
    ekf.reset(counts)
    with pytest.raises(InputError, match=r"heater_current_a must have shape \(2,\)"):
        ekf.update(DT_S, np.zeros(3), counts)
    with pytest.raises(InputError, match="heater_current_a must be finite"):
        ekf.update(DT_S, np.array([0.0, np.inf]), counts)
    with pytest.raises(InputError, match=r"counts must have shape \(2,\)"):
        ekf.update(DT_S, np.zeros(2), np.zeros((2, 1)))
    with pytest.raises(InputError, match="counts must be finite"):
        ekf.update(DT_S, np.zeros(2), [np.nan, 1800.0])
    with pytest.raises(InputError, match="counts must be ADC counts within"):
        ekf.update(DT_S, np.zeros(2), [-1.0, 1800.0])
    for dt in (0.0, -0.02, float("nan"), True, "0.02"):
        with pytest.raises(InputError, match="dt_s must be a finite number > 0"):
            ekf.update(dt, np.zeros(2), counts)
    # a refused update changes nothing
    before = ekf.mean
    with pytest.raises(InputError, match="counts must be finite"):
        ekf.update(DT_S, np.zeros(2), [np.nan, 1800.0])
    np.testing.assert_array_equal(ekf.mean, before)
