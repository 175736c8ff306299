"""The configuration EKF: consistent over seeded runs (NEES within its chi-square bounds, the
truth within 3 sigma), late frames applied at their capture time, curvatures that move only
while soft."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.stats import chi2

from twosr_mpc.config.tasks import wrap_angle
from twosr_mpc.errors import InputError
from twosr_mpc.estimators.configuration import ConfigurationEKF, ConfigurationEKFOptions
from twosr_mpc.model.camera import Camera
from twosr_mpc.model.kinematics import get_kinematics
from twosr_mpc.model.modes import input_columns
from twosr_mpc.model.sensors import EncoderBank
from twosr_mpc.model.wheels import wheel_functions
from twosr_mpc.plants.stepping import move_step

DT = 0.02
#: Seeded runs, each a rigid drive, a Case-1/Case-2 bend of VSS1 and a rigid drive again.
RUNS = 12
PHASES = ((2.0, (0, 0), (0.0, 0.0, 0.03, 0.01, 0.2)),
          (3.0, (1, 0), (0.05, 0.02, 0.0, 0.0, 0.0)),
          (2.0, (0, 0), (0.0, 0.0, -0.02, 0.02, -0.3)))
#: The wheels slip on the floor by this fraction (the filter assumes the same).
SLIP = 0.05
START = np.array([0.2, 0.2, 0.3, 10.0, -10.0])
#: The filter's prior: these standard deviations, its error drawn from them.
PRIOR_SIGMA = np.array([0.01, 0.01, 0.1, 5.0, 5.0])
#: The run-averaged NEES of a step must lie in its two-sided chi-square interval of this
#: probability on at least NEES_SHARE of the steps.
NEES_PROBABILITY = 0.95
NEES_SHARE = 0.90
#: The truth within 3 sigma of the estimate, coordinate by coordinate, on this share of steps.
THREE_SIGMA_SHARE = 0.99
#: Late frames give the estimate a zero-latency camera gives, to rounding.
LATENCY_TOL = 1e-9
#: The scalar steady state of a soft curvature's sigma against the filter's own, at rest with
#: every frame: relative, on the median over the frames of the last seconds (the filter's
#: sigma saw-tooths between frames; the resolution is its value as a frame is applied).
RESOLUTION_REL = 0.25


def _run(robot, seed, latency_s=None, phases=PHASES, drain_s=0.0, wheel_ratio=1.0,
         options=None):
    """The truth and the filter side by side: errors, covariances. The truth moves as the
    filter assumes: the wheels slip by SLIP, a soft curvature walks. With ``drain_s`` the
    filter goes on at rest for that long after the phases, given only the frames captured
    before their end. ``wheel_ratio``: the true wheels' radius over the model's (the floor
    moves by that much more than the encoders say)."""
    kin, vfun = get_kinematics(robot, "exact"), wheel_functions(robot)
    rng = np.random.default_rng(seed)
    cam_robot = robot if latency_s is None else dataclasses.replace(
        robot, sensors=dataclasses.replace(robot.sensors, camera_latency_s=latency_s))
    cam = Camera(cam_robot, np.random.default_rng([seed, 1]))
    enc = EncoderBank(robot)
    q, t = START.copy(), 0.0
    cam.reset(0.0, q)
    ekf = ConfigurationEKF(robot, options=options, dt_s=DT)
    ekf.reset(0.0, START + PRIOR_SIGMA * rng.standard_normal(5), PRIOR_SIGMA)
    walk = ekf.options.soft_curvature_sigma * np.sqrt(DT)
    for f in cam.step(0.0, q):
        ekf.correct(f)
    errors, covs = [], []
    for duration, mode, v in phases:
        cols = list(input_columns(mode))
        for _ in range(round(duration / DT)):
            vmat = np.asarray(vfun(q, mode))
            cmd = np.zeros(5)
            cmd[cols] = np.asarray(v)[cols]
            omega = vmat @ cmd  # the motors turn so; the floor sees them slip
            floor = omega * (1.0 + SLIP * rng.standard_normal(4))
            v_act = np.zeros(5)
            v_act[cols] = wheel_ratio * (np.linalg.pinv(vmat[:, cols]) @ floor)
            q = move_step(kin, robot, q, mode, v_act, DT)
            for j in (0, 1):  # what the filter assumes of a soft segment: a random walk
                if mode[j] == 1:
                    q[3 + j] += walk * rng.standard_normal()
            t += DT
            ekf.predict(mode, enc.step(omega, DT), DT, soft=(mode[0] == 1, mode[1] == 1))
            for f in cam.step(t, q):
                ekf.correct(f)
            e = q - ekf.mean
            e[2] = wrap_angle(e[2])
            errors.append(e)
            covs.append(ekf.covariance)
    end = t
    for _ in range(round(drain_s / DT)):
        t += DT
        ekf.predict((0, 0), np.zeros(4), DT, soft=(False, False))
        for f in cam.step(t, q):
            if f.capture_s <= end + 1e-12:
                ekf.correct(f)
    return np.array(errors), np.array(covs), ekf


@pytest.fixture(scope="module")
def runs(robot):
    return [_run(robot, seed)[:2] for seed in range(RUNS)]


@pytest.mark.closed_loop
def test_the_nees_lies_within_its_chi_square_bounds(runs):
    nees = np.array([[e @ np.linalg.solve(p, e) for e, p in zip(errs, covs, strict=True)]
                     for errs, covs in runs])  # (runs, steps)
    mean = nees.mean(axis=0)
    dof = RUNS * 5
    lo = chi2.ppf((1 - NEES_PROBABILITY) / 2, dof) / RUNS
    hi = chi2.ppf((1 + NEES_PROBABILITY) / 2, dof) / RUNS
    inside = (mean >= lo) & (mean <= hi)
    assert inside.mean() >= NEES_SHARE, (inside.mean(), mean.min(), mean.max())


def _coverage(runs):
    """Per coordinate, the share of all the runs' steps with the truth within 3 sigma."""
    z = np.concatenate([np.abs(errs) / np.sqrt(np.diagonal(covs, axis1=1, axis2=2))
                        for errs, covs, *_ in runs])
    return (z <= 3.0).mean(axis=0)


@pytest.mark.closed_loop
def test_the_truth_lies_within_three_sigma(runs):
    # coordinate by coordinate (all five at once hold only 0.9973**5 = 98.7 % of the time)
    cover = _coverage(runs)
    assert np.all(cover >= THREE_SIGMA_SHARE), cover


@pytest.mark.closed_loop
def test_a_late_frame_gives_what_a_prompt_one_would(robot):
    # the same frames (the same noise draws), one camera 66 ms late and one without latency:
    # applied at their capture time, they give the same estimate once all have arrived
    # (both go on at rest until the late camera's last frame of the motion has arrived)
    late = _run(robot, 4, latency_s=0.066, drain_s=0.1)[2]
    prompt = _run(robot, 4, latency_s=0.0, drain_s=0.1)[2]
    assert late.frames_used == prompt.frames_used > 100
    np.testing.assert_allclose(late.mean, prompt.mean, atol=LATENCY_TOL, rtol=0)
    np.testing.assert_allclose(late.covariance, prompt.covariance, rtol=LATENCY_TOL, atol=0)


def test_a_rigid_segments_curvature_moves_only_with_frames(robot):
    ekf = ConfigurationEKF(robot, dt_s=DT)
    ekf.reset(0.0, START, PRIOR_SIGMA)
    before_mean, before_cov = ekf.mean, ekf.covariance
    omega = np.asarray(wheel_functions(robot)(START, (0, 0))) @ np.array([0, 0, 0.03, 0, 0.1])
    for _ in range(50):
        ekf.predict((0, 0), omega, DT, soft=(False, False))
    assert np.array_equal(ekf.mean[3:], before_mean[3:])
    assert np.array_equal(ekf.covariance[3:, 3:], before_cov[3:, 3:])
    assert not np.array_equal(ekf.mean[:3], before_mean[:3])  # the body did move


def test_a_step_without_encoder_counts_moves_nothing(robot):
    # the motors hold the wheels: no count, no motion, and no odometry noise either
    ekf = ConfigurationEKF(robot, dt_s=DT)
    ekf.reset(0.0, START, PRIOR_SIGMA)
    mean, cov = ekf.mean, ekf.covariance
    for mode in ((0, 0), (1, 0), (1, 1)):
        ekf.predict(mode, np.zeros(4), DT, soft=(False, False))
    assert np.array_equal(ekf.mean, mean) and np.array_equal(ekf.covariance, cov)
    one_count = 2.0 * np.pi / robot.motors.encoder_counts_per_rev / DT
    ekf.predict((0, 0), np.array([one_count, 0.0, 0.0, 0.0]), DT, soft=(False, False))
    assert np.all(np.diag(ekf.covariance)[:3] > np.diag(cov)[:3])  # one count is motion


def test_a_soft_segments_curvature_walks(robot):
    # exact encoders and no slip: the walk alone moves the curvature's variance
    ekf = ConfigurationEKF(robot, options=ConfigurationEKFOptions(encoder_sigma_rad_s=0.0,
                                                                  wheel_slip_rel=0.0), dt_s=DT)
    ekf.reset(0.0, START, PRIOR_SIGMA)
    var0 = ekf.covariance[3, 3], ekf.covariance[4, 4]
    steps = 50
    for _ in range(steps):  # VSS1 soft, the wheels still
        ekf.predict((1, 0), np.zeros(4), DT, soft=(True, False))
    walk = ekf.options.soft_curvature_sigma**2 * DT * steps
    assert ekf.covariance[3, 3] == pytest.approx(var0[0] + walk, rel=1e-9)
    assert ekf.covariance[4, 4] == pytest.approx(var0[1], rel=1e-12)


def test_the_soft_curvature_resolution_is_the_filters_steady_state(robot):
    # a soft VSS1 at rest under the camera for 10 s: its curvature's sigma settles where
    # soft_curvature_resolution says (the wheels still, so only the walk and the frames act)
    ekf = ConfigurationEKF(robot, dt_s=DT)
    cam = Camera(robot, np.random.default_rng(3))
    ekf.reset(0.0, START, PRIOR_SIGMA)
    cam.reset(0.0, START)
    at_frames, t = [], 0.0
    for k in range(round(10.0 / DT)):
        t = (k + 1) * DT
        ekf.predict((1, 0), np.zeros(4), DT, soft=(True, False))
        frames = cam.step(t, START)
        for f in frames:
            ekf.correct(f)
        if frames and t > 5.0:
            at_frames.append(float(np.sqrt(ekf.covariance[3, 3])))
    resolution = ekf.soft_curvature_resolution()
    assert 0.0 < resolution < robot.tolerances.curvature_per_m / 4.0
    assert np.median(at_frames) == pytest.approx(resolution, rel=RESOLUTION_REL)
    # a rigid segment's curvature is known far better, and the walk is what makes the difference
    assert np.sqrt(ekf.covariance[4, 4]) < resolution / 3.0
    still = ConfigurationEKF(robot, options=ConfigurationEKFOptions(soft_curvature_sigma=0.0))
    assert still.soft_curvature_resolution() == 0.0


def test_bad_filter_input_is_refused(robot):
    ekf = ConfigurationEKF(robot, dt_s=DT)
    with pytest.raises(InputError, match="before reset"):
        ekf.predict((0, 0), np.zeros(4), DT, soft=(False, False))
    with pytest.raises(InputError, match="prior mean must be 5 finite"):
        ekf.reset(0.0, [0.0, 0.0])
    with pytest.raises(InputError, match="prior sigma must be 5 positive"):
        ekf.reset(0.0, START, [0.0] * 5)
    ekf.reset(0.0, START)
    with pytest.raises(InputError, match="wheel speeds must be 4 finite"):
        ekf.predict((0, 0), [np.nan] * 4, DT, soft=(False, False))
    cam = Camera(robot, np.random.default_rng(0))
    cam.reset(0.0, START)
    frame = cam.step(1.0, START)[-1]  # captured at 0.9 s, after the filter's 0 s
    with pytest.raises(InputError, match="captured after"):
        ekf.correct(frame)


#: The true wheels' radius over the model's in the wheel-scale tests: robot 0 of the sampled
#: robots (2.5 % larger), within the robot file's +-3 %.
WHEEL_RATIO = 1.025
#: Longer drives than PHASES, so that an odometry bias shows: two rigid drives of 4 s.
LONG_PHASES = ((4.0, (0, 0), (0.0, 0.0, 0.06, 0.02, 0.3)),
               (4.0, (0, 0), (0.0, 0.0, -0.05, 0.03, -0.2)))
#: Runs of the same drives without the wheel-scale state, to show that it is needed: without it
#: x holds 3 sigma on about 63 % of the steps, far below THREE_SIGMA_SHARE, so a few suffice.
FIXED_SCALE_RUNS = 4


@pytest.mark.closed_loop
def test_wheels_unlike_the_model_keep_the_truth_within_three_sigma(robot):
    runs = [_run(robot, seed, phases=LONG_PHASES, wheel_ratio=WHEEL_RATIO)
            for seed in range(RUNS)]
    cover = _coverage(runs)
    assert np.all(cover >= THREE_SIGMA_SHARE), cover
    # the frames teach the filter the scale: nearer the truth than the prior's 1, and sure of it
    scales = np.array([ekf.wheel_scale for _, _, ekf in runs])
    assert np.all(np.abs(scales[:, 0] - WHEEL_RATIO) < np.abs(1.0 - WHEEL_RATIO))
    assert np.all(scales[:, 1] < robot.variation.wheel_radius_rel / np.sqrt(3.0))
    # without the scale the first of the same runs are too sure of the odometry
    fixed = [_run(robot, seed, phases=LONG_PHASES, wheel_ratio=WHEEL_RATIO,
                  options=ConfigurationEKFOptions(wheel_scale_sigma=0.0))
             for seed in range(FIXED_SCALE_RUNS)]
    fixed_cover = _coverage(fixed)
    assert np.any(fixed_cover < THREE_SIGMA_SHARE), fixed_cover


@pytest.mark.parametrize("bad", [-0.01, float("nan"), "wide"])
def test_a_bad_wheel_scale_sigma_is_refused(robot, bad):
    with pytest.raises(InputError, match="wheel_scale_sigma must be a finite number >= 0"):
        ConfigurationEKF(robot, options=ConfigurationEKFOptions(wheel_scale_sigma=bad),
                         dt_s=DT)
