"""The overhead camera that tracks the robot as the paper did (§V): three markers, their poses
with noise, frames at a fixed rate that arrive late or not at all, and the configuration the
paper computes from them, assuming constant curvature.

**Markers.** One sits on the fibre's connector, the middle link; its pose is the body frame
{b0}. One sits on each LU, rigidly fixed to its segment's end frame {bj}, ``lu_marker_offset_m``
outwards along the frame's x axis (−x for LU1, +x for LU2, as the wheels are). A frame reports
each marker's world pose ``(x, y, theta)`` with white noise: ``marker_position_noise_m`` per
axis and ``marker_angle_noise_rad`` (``[sensors]`` of the robot file).

**Configuration from a frame.** x, y and phi are the body marker's. Each curvature comes from its
LU marker's pose relative to the body marker, in the body marker's frame: the relative angle is
``-kappa1 l`` or ``+kappa2 l`` exactly, and the relative position is a known function of the
curvature (the end frames of eq. 7 and the marker's offset). The curvature is the weighted least
squares fit of both (Gauss-Newton from the angle's value, with the AD Jacobian of the CasADi
geometry), each weighted by its noise: the relative angle ``sqrt(2)`` times the marker's, the
relative position ``sqrt(2 sigma_p^2 + |r|^2 sigma_theta^2)``, where the body marker's angle
noise turns the lever ``|r|`` into position noise. A relative angle past ``pi`` (a curvature
beyond ``pi / l``) wraps; the fit starts from the three unwrappings and keeps the best.

**Timing.** Frames are captured at ``k / camera_rate_hz`` from the start of a task; a frame shows
the configuration at its capture time (linearly interpolated between the two control samples
around it) and reaches the controller ``camera_latency_s`` later, unless it is dropped (each with
``camera_drop_probability``). Nothing is delivered before it has arrived.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from twosr_mpc.config.params import Robot
from twosr_mpc.errors import InputError
from twosr_mpc.model.bound import BoundFunction
from twosr_mpc.model.geometry import end_frames_sym
from twosr_mpc.model.modes import as_q

__all__ = ["MARKERS", "GAUSS_NEWTON_STEPS", "CameraFrame", "Camera", "marker_poses",
           "marker_poses_sym", "relative_marker_poses", "configuration_from_markers"]

#: The markers of a frame, in the order of its rows.
MARKERS = ("body", "lu1", "lu2")
#: Gauss-Newton iterations of each curvature's fit (the residual is smooth and the start is
#: the angle's exact value; three already reach double precision on noiseless frames).
GAUSS_NEWTON_STEPS = 6


def _wrap(a: float) -> float:
    """An angle wrapped into [-pi, pi) (as :func:`twosr_mpc.config.tasks.wrap_angle`, which
    the model layer may not import)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class _MarkerFunctions:
    #: kappa -> the LU marker's pose (x, y, theta) in {b0}, one Function per LU
    local: tuple[ca.Function, ca.Function]
    #: (kappa starts (1 x 3), relative pose (3), weights (3)) -> (fitted kappas, costs), both
    #: 1 x 3: the Gauss-Newton fit unrolled, from each start at once
    fit: tuple[ca.Function, ca.Function]


def _residual(rel: ca.SX, pred: ca.SX) -> ca.SX:
    """The measured relative pose less the predicted one, its angle wrapped."""
    res = rel - pred
    return ca.vertcat(res[0], res[1], ca.atan2(ca.sin(res[2]), ca.cos(res[2])))


@functools.lru_cache(maxsize=16)
def _marker_functions(robot: Robot) -> _MarkerFunctions:
    g = robot.geometry
    offset = robot.sensors.lu_marker_offset_m
    local, fit = [], []
    for j in (0, 1):
        k = ca.SX.sym("kappa")
        frames = end_frames_sym(k if j == 0 else 0.0, k if j == 1 else 0.0, g)
        x, y, th = frames[j]
        out_x = -offset if j == 0 else offset
        pose = ca.vertcat(x + ca.cos(th) * out_x, y + ca.sin(th) * out_x, th)
        f_pose = ca.Function(f"lu{j + 1}_marker", [k], [pose])
        f_jac = ca.Function(f"lu{j + 1}_marker_jac", [k], [ca.jacobian(pose, k)])
        k0, rel, w = ca.SX.sym("k0"), ca.SX.sym("rel", 3), ca.SX.sym("w", 3)

        kk = k0
        for _ in range(GAUSS_NEWTON_STEPS):
            wj = w * f_jac(kk)
            a = ca.sumsqr(wj)
            step = ca.dot(wj, w * _residual(rel, f_pose(kk))) / ca.fmax(a, 1e-300)
            kk = kk + ca.if_else(a > 0, step, 0.0)
        cost = ca.sumsqr(w * _residual(rel, f_pose(kk)))
        one = ca.Function(f"lu{j + 1}_fit", [k0, rel, w], [kk, cost])
        local.append(f_pose)
        fit.append(one.map(3))
    return _MarkerFunctions((local[0], local[1]), (fit[0], fit[1]))


def relative_marker_poses(q: object, robot: Robot) -> np.ndarray:
    """Each LU marker's pose in the body frame {b0}, shape (2, 3)."""
    qa = as_q(q)
    f = _marker_functions(robot)
    return np.array([np.asarray(f.local[j](qa[3 + j])).ravel() for j in (0, 1)])


def marker_poses_sym(q: ca.SX, robot: Robot) -> ca.SX:
    """The three markers' world poses stacked ``(x, y, theta)`` per marker in :data:`MARKERS`
    order, shape (9,), as a CasADi expression of q (the angles not wrapped): the body marker
    at {b0}, each LU marker ``lu_marker_offset_m`` outwards from its end frame."""
    offset = robot.sensors.lu_marker_offset_m
    frames = end_frames_sym(q[3], q[4], robot.geometry)
    c, s = ca.cos(q[2]), ca.sin(q[2])
    rows = [q[0], q[1], q[2]]
    for j, (x, y, th) in enumerate(frames):
        out_x = -offset if j == 0 else offset
        mx, my = x + ca.cos(th) * out_x, y + ca.sin(th) * out_x
        rows += [q[0] + c * mx - s * my, q[1] + s * mx + c * my, q[2] + th]
    return ca.vertcat(*rows)


@functools.lru_cache(maxsize=16)
def _world_markers(robot: Robot) -> ca.Function:
    q = ca.SX.sym("q", 5)
    return ca.Function("markers", [q], [ca.densify(marker_poses_sym(q, robot))])


def marker_poses(q: object, robot: Robot) -> np.ndarray:
    """The three markers' world poses ``(x, y, theta)`` (rows in :data:`MARKERS` order) of the
    configuration q, without noise, shape (3, 3)."""
    return np.asarray(_world_markers(robot)(as_q(q))).reshape(3, 3)


def _fit_curvature(robot: Robot, j: int, rel: np.ndarray, sigma_p: float,
                   sigma_th: float) -> float:
    """Segment j's curvature from its LU marker's relative pose ``rel`` (module docstring)."""
    length = robot.geometry.segment_length_m
    sign = -1.0 if j == 0 else 1.0  # theta = sign * kappa * l
    starts = [sign * (rel[2] + 2.0 * math.pi * turns) / length for turns in (-1, 0, 1)]
    w = [1.0 / sigma_p, 1.0 / sigma_p, 1.0 / sigma_th]
    kappas, costs = _marker_functions(robot).fit[j](np.array([starts]), rel, w)
    kappas, costs = np.asarray(kappas).ravel(), np.asarray(costs).ravel()
    return float(kappas[int(np.argmin(costs))])


def configuration_from_markers(markers: object, robot: Robot) -> np.ndarray:
    """The configuration a frame's three marker poses give (module docstring), shape (5,).

    Parameters
    ----------
    markers : array_like, shape (3, 3)
        World poses ``(x, y, theta)`` of the body, LU1 and LU2 markers.
    robot : Robot

    Raises
    ------
    InputError
        For markers that are not a finite (3, 3) array.
    """
    try:
        m = np.asarray(markers, dtype=float)
    except (TypeError, ValueError):
        raise InputError("markers must be a (3, 3) array of numbers") from None
    if m.shape != (3, 3) or not np.all(np.isfinite(m)):
        raise InputError(f"markers must be a finite (3, 3) array, got shape {m.shape}")
    sens = robot.sensors
    x, y, phi = m[0]
    c, s = math.cos(phi), math.sin(phi)
    q = np.array([x, y, _wrap(phi), 0.0, 0.0])
    for j in (0, 1):
        dx, dy = m[1 + j, 0] - x, m[1 + j, 1] - y
        rel = np.array([c * dx + s * dy, -s * dx + c * dy, _wrap(m[1 + j, 2] - phi)])
        lever2 = rel[0] ** 2 + rel[1] ** 2
        sigma_p = math.sqrt(2.0 * sens.marker_position_noise_m ** 2
                            + lever2 * sens.marker_angle_noise_rad ** 2)
        sigma_th = math.sqrt(2.0) * sens.marker_angle_noise_rad
        # a noiseless camera: any positive weights give the exact fit
        q[3 + j] = _fit_curvature(robot, j, rel, sigma_p if sigma_p > 0 else 1e-6,
                                  sigma_th if sigma_th > 0 else 1e-6)
    return q


@dataclass(frozen=True)
class CameraFrame:
    """One camera frame as the controller receives it.

    Attributes
    ----------
    capture_s : float
        When the image was taken (s from the start of the task).
    arrival_s : float
        When it reached the controller: ``capture_s + camera_latency_s``.
    markers : ndarray, shape (3, 3)
        The measured world poses of the body, LU1 and LU2 markers.
    robot : Robot
        The robot whose geometry turns the markers into a configuration.
    """

    capture_s: float
    arrival_s: float
    markers: np.ndarray
    robot: Robot = field(repr=False, compare=False)

    @functools.cached_property
    def q(self) -> np.ndarray:
        """The configuration computed from the markers as the paper does
        (:func:`configuration_from_markers`), shape (5,); computed when first asked for (the
        configuration filter corrects with the markers themselves)."""
        return configuration_from_markers(self.markers, self.robot)


class Camera:
    """The overhead camera of a plant: frames at its rate, noisy, late, sometimes dropped.

    Parameters
    ----------
    robot : Robot
        The true robot (its geometry places the markers; ``[sensors]`` gives the camera).
    rng : numpy.random.Generator
        The source of the markers' noise and of the drops.
    """

    def __init__(self, robot: Robot, rng: np.random.Generator) -> None:
        self.robot = robot
        self._rng = rng
        self._markers = BoundFunction(_world_markers(robot))
        sens = robot.sensors
        self.period_s = 1.0 / sens.camera_rate_hz
        self.latency_s = sens.camera_latency_s
        self.reset(0.0, np.zeros(5))

    def reset(self, t_s: float, q: object) -> None:
        """A new task at ``t_s`` with the robot at q: frame 0 is captured then."""
        self._t0 = float(t_s)
        self._next = 0  # the index of the next frame to capture
        self._last = (float(t_s), as_q(q).copy())
        self._in_flight: list[CameraFrame] = []
        self._capture_until(float(t_s), self._last[1])

    def _capture_until(self, t_s: float, q: np.ndarray) -> None:
        """Capture every frame due up to ``t_s`` (inclusive), the configuration linearly
        interpolated between the last sample and this one."""
        t_prev, q_prev = self._last
        sens = self.robot.sensors
        while True:
            capture = self._t0 + self._next * self.period_s
            if capture > t_s + 1e-12:
                break
            self._next += 1
            if self._rng.random() < sens.camera_drop_probability:
                continue
            if t_s > t_prev:
                a = min(max((capture - t_prev) / (t_s - t_prev), 0.0), 1.0)
                q_cap = q_prev + a * (q - q_prev)
            else:
                q_cap = q
            noise = np.empty((3, 3))
            noise[:, :2] = sens.marker_position_noise_m * self._rng.standard_normal((3, 2))
            noise[:, 2] = sens.marker_angle_noise_rad * self._rng.standard_normal(3)
            markers = self._markers(q_cap)[0].reshape(3, 3) + noise
            markers[:, 2] = [_wrap(a) for a in markers[:, 2]]
            self._in_flight.append(CameraFrame(
                capture_s=capture, arrival_s=capture + self.latency_s, markers=markers,
                robot=self.robot))

    def step(self, t_s: float, q: object) -> list[CameraFrame]:
        """The robot is at q at time ``t_s`` (after the last call's time): capture the frames
        due since, and return those that have arrived by ``t_s``, oldest first."""
        t = float(t_s)
        qa = as_q(q)
        if not t >= self._last[0]:
            raise InputError(f"camera time must not go back: {t:g} s after {self._last[0]:g} s")
        self._capture_until(t, qa)
        self._last = (t, qa.copy())
        ready = [f for f in self._in_flight if f.arrival_s <= t + 1e-12]
        self._in_flight = [f for f in self._in_flight if f.arrival_s > t + 1e-12]
        return ready
