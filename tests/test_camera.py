"""The overhead camera: marker poses and the constant-curvature configuration they give, the
noise the geometry turns them into, and frames that arrive late, in order, or not at all."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from twosr_mpc.config.params import ConfigError, robot_as_dict, robot_from_dict
from twosr_mpc.config.tasks import wrap_angle
from twosr_mpc.errors import InputError
from twosr_mpc.model.camera import (
    Camera,
    configuration_from_markers,
    marker_poses,
    relative_marker_poses,
)

#: A noiseless frame gives the configuration back to rounding.
ROUND_TRIP_TOL = 1e-9
#: Frames for the noise statistics, and how far a sample's standard deviation may be from its
#: expected value (relative): 4 sigma of the sample standard deviation of n normal draws.
NOISE_FRAMES = 2000
STD_REL_TOL = 4.0 / math.sqrt(2.0 * NOISE_FRAMES)
#: Frames for the drop statistics; the share dropped within this many binomial sigmas.
DROP_FRAMES = 3000
DROP_SIGMAS = 4.0
#: Capture and arrival times are exact multiples of the period plus the latency, to rounding.
TIME_TOL_S = 1e-9


def _noiseless(robot, **overrides):
    sensors = dataclasses.replace(robot.sensors, marker_position_noise_m=0.0,
                                  marker_angle_noise_rad=0.0, camera_drop_probability=0.0)
    sensors = dataclasses.replace(sensors, **overrides)
    return dataclasses.replace(robot, sensors=sensors)


def _error(q_hat, q):
    e = np.asarray(q_hat, dtype=float) - np.asarray(q, dtype=float)
    e[2] = wrap_angle(e[2])
    return e


def test_a_noiseless_frame_gives_the_configuration_back(robot):
    rng = np.random.default_rng(7)
    lim = robot.geometry.kappa_max_per_m
    for _ in range(100):  # curvatures up to the limit: relative angles past pi wrap
        q = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-4, 4),
                      rng.uniform(-lim, lim), rng.uniform(-lim, lim)])
        q_hat = configuration_from_markers(marker_poses(q, robot), robot)
        assert np.max(np.abs(_error(q_hat, q))) < ROUND_TRIP_TOL


def test_the_markers_sit_on_the_body_frame_and_outside_the_end_frames(robot):
    from twosr_mpc.model.geometry import end_frames

    q = np.array([0.1, -0.2, 0.4, 25.0, -12.0])
    m = marker_poses(q, robot)
    np.testing.assert_allclose(m[0], q[:3])
    rel = relative_marker_poses(q, robot)
    frames = end_frames(q, robot, frame="body")
    offset = robot.sensors.lu_marker_offset_m
    for j, sign in ((0, -1.0), (1, 1.0)):  # LU1 lies along -x of {b1}, LU2 along +x of {b2}
        x, y, th = frames[j]
        np.testing.assert_allclose(rel[j], [x + sign * offset * math.cos(th),
                                            y + sign * offset * math.sin(th), th])
    # the relative angle is -kappa1 l and +kappa2 l
    length = robot.geometry.segment_length_m
    assert rel[0, 2] == pytest.approx(-q[3] * length)
    assert rel[1, 2] == pytest.approx(q[4] * length)


def test_the_noise_of_a_frame_follows_from_the_markers(robot):
    sens = robot.sensors
    cam = Camera(dataclasses.replace(
        robot, sensors=dataclasses.replace(sens, camera_drop_probability=0.0)),
        np.random.default_rng(3))
    q = np.array([0.2, 0.2, 0.3, 20.0, -10.0])
    cam.reset(0.0, q)
    frames = []
    t = 0.0
    while len(frames) < NOISE_FRAMES:
        t += 0.02
        frames += cam.step(t, q)
    errors = np.array([_error(f.q, q) for f in frames[:NOISE_FRAMES]])
    std = errors.std(axis=0)
    # the pose is the body marker's own
    for i in (0, 1):
        assert abs(std[i] / sens.marker_position_noise_m - 1.0) < STD_REL_TOL
    assert abs(std[2] / sens.marker_angle_noise_rad - 1.0) < STD_REL_TOL
    # each curvature: the relative angle alone would give sqrt(2) sigma_theta / l; the fit also
    # uses the relative position, so it is no noisier, and the angle dominates at these values
    angle_only = math.sqrt(2.0) * sens.marker_angle_noise_rad / robot.geometry.segment_length_m
    for j in (3, 4):
        assert std[j] < angle_only * (1.0 + STD_REL_TOL)
        assert std[j] > 0.8 * angle_only
    # and no bias beyond what the sample allows
    assert np.all(np.abs(errors.mean(axis=0)) < 4.0 * std / math.sqrt(NOISE_FRAMES))


def test_frames_are_captured_at_the_rate_and_arrive_after_the_latency(robot):
    clean = _noiseless(robot)
    cam = Camera(clean, np.random.default_rng(0))
    period, latency = 1.0 / clean.sensors.camera_rate_hz, clean.sensors.camera_latency_s
    q0 = np.array([0.0, 0.0, 0.0, 5.0, -5.0])
    velocity = np.array([0.01, -0.02, 0.1, 2.0, -1.0])  # per second
    cam.reset(0.0, q0)
    frames, dt = [], 0.02
    for k in range(1, 501):
        t = k * dt
        arrived = cam.step(t, q0 + velocity * t)
        assert all(f.arrival_s <= t + TIME_TOL_S for f in arrived)  # nothing from the future
        frames += arrived
    captures = np.array([f.capture_s for f in frames])
    n = len(frames)
    np.testing.assert_allclose(captures, np.arange(n) * period, atol=TIME_TOL_S)  # in order
    np.testing.assert_allclose([f.arrival_s for f in frames], captures + latency,
                               atol=TIME_TOL_S)
    assert captures[-1] + latency <= 500 * dt + TIME_TOL_S < captures[-1] + latency + period
    # each frame shows the robot where it was at the capture, not at the arrival
    for f in frames:
        assert np.max(np.abs(_error(f.q, q0 + velocity * f.capture_s))) < ROUND_TRIP_TOL


def test_dropped_frames_are_about_their_probability_and_the_rest_arrive(robot):
    p = 0.1
    cam = Camera(_noiseless(robot, camera_drop_probability=p), np.random.default_rng(5))
    period = 1.0 / robot.sensors.camera_rate_hz
    q = np.zeros(5)
    cam.reset(0.0, q)
    frames, t = [], 0.0
    while t < DROP_FRAMES * period:
        t += 0.02
        frames += cam.step(t, q)
    captured = int(math.floor((t - 1e-12) / period)) + 1
    share = 1.0 - len(frames) / captured
    assert abs(share - p) < DROP_SIGMAS * math.sqrt(p * (1 - p) / captured)
    indices = np.round(np.array([f.capture_s for f in frames]) / period)
    assert np.all(np.diff(indices) >= 1)  # each frame once, in capture order


def test_the_same_seed_gives_the_same_frames(robot):
    def run(seed):
        cam = Camera(robot, np.random.default_rng(seed))
        cam.reset(0.0, np.zeros(5))
        out = []
        for k in range(1, 60):
            out += cam.step(k * 0.02, np.zeros(5))
        return np.array([f.markers for f in out])

    a, b, c = run(11), run(11), run(12)
    np.testing.assert_array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_bad_camera_input_is_refused(robot):
    with pytest.raises(InputError, match=r"finite \(3, 3\) array"):
        configuration_from_markers(np.zeros((2, 3)), robot)
    with pytest.raises(InputError, match=r"finite \(3, 3\) array"):
        configuration_from_markers(np.full((3, 3), np.nan), robot)
    with pytest.raises(InputError, match="array of numbers"):
        configuration_from_markers([["a"] * 3] * 3, robot)
    cam = Camera(robot, np.random.default_rng(0))
    cam.reset(1.0, np.zeros(5))
    with pytest.raises(InputError, match="must not go back"):
        cam.step(0.5, np.zeros(5))


@pytest.mark.parametrize(("key", "value", "message"), [
    ("camera_drop_probability", 1.0, "camera_drop_probability must be < 1"),
    ("marker_angle_noise_rad", -0.1, "marker_angle_noise_rad"),
    ("camera_rate_hz", 0.0, "camera_rate_hz"),
])
def test_a_robot_file_with_a_bad_camera_is_refused(robot, key, value, message):
    data = robot_as_dict(robot)
    data["sensors"][key] = value
    with pytest.raises(ConfigError, match=message):
        robot_from_dict(data, "robot file test.toml")


def test_a_robot_file_without_sensors_gets_the_default_camera(robot):
    from twosr_mpc.config.params import DEFAULT_SENSORS

    data = robot_as_dict(robot)
    del data["sensors"]
    assert robot_from_dict(data).sensors == DEFAULT_SENSORS
    assert robot.sensors == DEFAULT_SENSORS  # the shipped file states the defaults
