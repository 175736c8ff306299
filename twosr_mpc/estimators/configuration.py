"""The configuration estimator: an extended Kalman filter on the CasADi kinematics, driven by the
wheel encoders and corrected by the camera's late frames at their capture time.

**Prediction** (every control step). The wheels' measured speeds ``omega`` over the step give
the input the plant's wheels would: the least squares ``v = V(q, sigma)^+ omega`` over the
columns the mode allows (as the plant fits them), and the configuration moves by one RK4 step
of ``q_dot = J(q, sigma) v``. Both are one CasADi Function per mode, with its AD Jacobians in q
and in omega. The process noise is the encoders' (``encoder_sigma_rad_s`` per wheel, plus
``wheel_slip_rel`` of each wheel's speed) through the omega Jacobian (none in a step in which
no encoder counted: the robot stood still, and a wheel's count errors telescope rather than add
up), and, while a segment is
estimated soft, a random walk of its curvature (``soft_curvature_sigma``): nothing else moves a
curvature, so a rigid segment's stays exactly where the camera put it.

**The wheels' scale** is a sixth state: the true wheel radius over the model's, 1 with the
robot file's ``[variation]`` spread as its prior. The encoders' speeds are multiplied by it
before the kinematics. A robot whose wheels are 2.5 % larger than the file's drives 2.5 % further
than its encoders say, a bias that white noise cannot describe: without the state the filter
was too sure after every drive (3σ held on 61 % of a run's steps in y on such a robot). The
frames teach it the scale during drives; at rest it keeps what it learned.

**Correction** (each camera frame). The measurement is the three markers' world poses
(:func:`twosr_mpc.model.camera.marker_poses`, symbolic here), their angles' innovations wrapped,
with the camera's own noise. A frame is applied at its capture time: the filter keeps the last
``history_s`` of its steps (state, covariance, mode, wheel speeds), goes back to the step in
which the frame was captured, predicts to the capture time within it, corrects, and predicts
forward again through the stored steps. So a frame's latency costs no bias, and no estimate
uses a frame before it has arrived. A frame older than the history is not used (counted in
:attr:`ConfigurationEKF.stale_frames`).
"""

from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from twosr_mpc.config.params import Robot
from twosr_mpc.config.tasks import wrap_angle
from twosr_mpc.errors import InputError, require_number
from twosr_mpc.model.bound import BoundFunction
from twosr_mpc.model.camera import CameraFrame, marker_poses_sym
from twosr_mpc.model.kinematics import check_model, jacobian_sym, rk4_step
from twosr_mpc.model.modes import MODES, as_sigma, input_columns
from twosr_mpc.model.wheels import configuration_matrix_sym

__all__ = ["ConfigurationEKF", "ConfigurationEKFOptions"]


@dataclass(frozen=True)
class ConfigurationEKFOptions:
    """Settings of :class:`ConfigurationEKF`.

    Attributes
    ----------
    encoder_sigma_rad_s : float or None
        Standard deviation of a wheel's measured speed (rad/s). ``None``: the encoder's
        quantisation, one count over a step, ``(2 pi / counts) / (dt sqrt(6))`` (the difference
        of two independent uniform rounding errors).
    wheel_slip_rel : float
        A wheel's speed as it reaches the floor differs from its encoder's by this fraction
        (standard deviation): the lateral wheels slip while the fibre bends (paper §V).
        ASSUMPTION.
    soft_curvature_sigma : float
        Random walk of a soft segment's curvature, 1/m per square-root second: what the
        kinematics do not explain while the alloy is molten (its own elasticity, the slack the
        paper reports). ASSUMPTION. It sets how finely a soft curvature can be known
        (:meth:`ConfigurationEKF.soft_curvature_resolution`, 0.19 1/m with the paper profile):
        a bend can end confidently within a curvature tolerance only if twice that resolution
        is well inside it, which 2 1/m per square-root second (0.59 1/m) was not.
    initial_sigma : tuple of 5 floats or None
        The prior's standard deviations at :meth:`ConfigurationEKF.reset` when it is given none;
        ``None``: the camera's own (position, heading) and the constant-curvature fit's
        angle-only figure for the curvatures.
    history_s : float
        How much of the past the filter keeps to apply late frames (s); at least the camera's
        latency plus a frame.
    wheel_scale_sigma : float or None
        The prior standard deviation of the wheels' scale, the true wheel radius over the
        model's: the filter estimates it as a sixth state, since an odometry that is a few
        per cent long or short is a bias that no white noise describes. ``None``: the robot
        file's ``[variation]`` spread, uniform over ``1 +- wheel_radius_rel``, so
        ``wheel_radius_rel / sqrt(3)``; 0 keeps the scale at 1.
    """

    encoder_sigma_rad_s: float | None = None
    wheel_slip_rel: float = 0.05
    soft_curvature_sigma: float = 0.5
    initial_sigma: tuple[float, float, float, float, float] | None = None
    history_s: float = 0.5
    wheel_scale_sigma: float | None = None


@dataclass
class _Step:
    """One control step of the filter: the estimate at its start and what moved it on."""

    t_s: float
    x: np.ndarray
    p: np.ndarray
    mode: tuple[int, int] | None = None  # None: nothing moved (a segment part-molten)
    omega: np.ndarray = field(default_factory=lambda: np.zeros(4))
    dt_s: float = 0.0
    soft: tuple[bool, bool] = (False, False)


@functools.lru_cache(maxsize=32)
def _motion_function(robot: Robot, model: str, mode: tuple[int, int]) -> ca.Function:
    """(q, omega, h) -> (q_next, dq_next/dq, dq_next/domega) in mode."""
    q, w, h = ca.SX.sym("q", 5), ca.SX.sym("omega", 4), ca.SX.sym("h")
    cols = list(input_columns(mode))
    vmat = configuration_matrix_sym(q, list(map(float, mode)), robot)[:, cols]
    vc = ca.solve(ca.mtimes(vmat.T, vmat), ca.mtimes(vmat.T, w))
    v = ca.SX.zeros(5)
    for i, c in enumerate(cols):
        v[c] = vc[i]
    sig = [float(mode[0]), float(mode[1])]
    jac = ca.Function("J", [q], [jacobian_sym(q, sig, robot, model)])
    q_next = rk4_step(lambda x: ca.mtimes(jac(x), v), q, h)
    return ca.Function(f"motion_{mode[0]}{mode[1]}", [q, w, h],
                       [ca.densify(q_next), ca.densify(ca.jacobian(q_next, q)),
                        ca.densify(ca.jacobian(q_next, w))])


@functools.lru_cache(maxsize=16)
def _marker_function(robot: Robot) -> ca.Function:
    """q -> (the three markers' world poses stacked (9), their Jacobian (9, 5))."""
    q = ca.SX.sym("q", 5)
    z = marker_poses_sym(q, robot)
    return ca.Function("markers", [q], [ca.densify(z), ca.densify(ca.jacobian(z, q))])


#: The angle rows of the stacked marker measurement.
_ANGLE_ROWS = (2, 5, 8)


class ConfigurationEKF:
    """The configuration's mean and covariance from the encoders and the camera.

    Parameters
    ----------
    robot : Robot
        The controller's robot (its model; the camera's values from its ``[sensors]``).
    model : {"exact", "paper"}
        The kinematic model the prediction uses.
    options : ConfigurationEKFOptions, optional
    dt_s : float
        The control period, for the encoders' quantisation.

    Attributes
    ----------
    stale_frames : int
        Frames that arrived older than the history and were not used.
    frames_used : int
    """

    def __init__(self, robot: Robot, model: str = "exact",
                 options: ConfigurationEKFOptions | None = None, dt_s: float = 0.02) -> None:
        self.robot = robot
        self.model = check_model(model)
        self.options = options or ConfigurationEKFOptions()
        opt = self.options
        if opt.encoder_sigma_rad_s is None:
            count = 2.0 * math.pi / robot.motors.encoder_counts_per_rev
            self._enc_sigma = count / (dt_s * math.sqrt(6.0))
        else:
            self._enc_sigma = float(opt.encoder_sigma_rad_s)
        sens = robot.sensors
        sp, sa = sens.marker_position_noise_m, sens.marker_angle_noise_rad
        self._r = np.diag(np.tile([sp**2, sp**2, sa**2], 3)) + 1e-18 * np.eye(9)
        if opt.initial_sigma is None:
            k_sigma = math.sqrt(2.0) * sa / robot.geometry.segment_length_m
            self._p0 = np.diag(np.square([sp, sp, sa, k_sigma, k_sigma]))
        else:
            self._p0 = np.diag(np.square(np.asarray(opt.initial_sigma, dtype=float)))
        if opt.wheel_scale_sigma is None:
            scale_sigma = robot.variation.wheel_radius_rel / math.sqrt(3.0)
        else:
            scale_sigma = require_number(opt.wheel_scale_sigma, "wheel_scale_sigma", strict=False)
        self._scale_var = scale_sigma**2
        self._markers = BoundFunction(_marker_function(robot))
        # every mode's odometry built now (once per process), not in the control step that
        # first moves in it (100-300 ms each)
        self._motion: dict[tuple[int, int], BoundFunction] = {
            mode: BoundFunction(_motion_function(robot, self.model, mode)) for mode in MODES}
        self._history: list[_Step] = []
        self.stale_frames = 0
        self.frames_used = 0

    # -- state ---------------------------------------------------------------------------------

    def reset(self, t_s: float, mean: object, sigma: object | None = None) -> None:
        """Start at ``t_s`` from a prior: ``mean`` (5,) and the standard deviations ``sigma``
        (5,; default ``options.initial_sigma`` or the camera's own). A frame captured at or
        after ``t_s`` then corrects it; with a wide prior the first frame decides."""
        x = np.asarray(mean, dtype=float)
        if x.shape != (5,) or not np.all(np.isfinite(x)):
            raise InputError(f"the prior mean must be 5 finite numbers, got {mean!r}")
        if sigma is None:
            p0 = self._p0.copy()
        else:
            sd = np.asarray(sigma, dtype=float)
            if sd.shape != (5,) or not np.all(np.isfinite(sd)) or np.any(sd <= 0):
                raise InputError(f"the prior sigma must be 5 positive numbers, got {sigma!r}")
            p0 = np.diag(sd**2)
        # the sixth state: the wheels' scale, 1 (the model's radius) with its prior spread
        x6 = np.append(x, 1.0)
        p6 = np.zeros((6, 6))
        p6[:5, :5] = p0
        p6[5, 5] = self._scale_var
        self._history = [_Step(float(t_s), x6, p6)]
        self.stale_frames = 0
        self.frames_used = 0

    @property
    def t_s(self) -> float:
        """The time of the estimate (s)."""
        return self._history[-1].t_s

    @property
    def mean(self) -> np.ndarray:
        """The configuration now, shape (5,)."""
        return self._history[-1].x[:5].copy()

    @property
    def covariance(self) -> np.ndarray:
        """Its covariance, shape (5, 5) (with the wheel scale's uncertainty in it)."""
        return self._history[-1].p[:5, :5].copy()

    @property
    def wheel_scale(self) -> tuple[float, float]:
        """The wheels' scale (true radius over the model's): its mean and standard
        deviation."""
        last = self._history[-1]
        return float(last.x[5]), math.sqrt(max(float(last.p[5, 5]), 0.0))

    def soft_curvature_resolution(self) -> float:
        """The standard deviation this filter settles to on a soft segment's curvature at
        rest, as the planners see it (1/m): the finest a bend can be judged while the alloy is
        molten.

        The scalar steady state of the curvature's random walk (``q`` =
        ``soft_curvature_sigma**2``) corrected every ``T = 1 / (rate (1 - drop))`` seconds by a
        frame whose curvature has the variance ``r = (sigma_angle / l)**2`` (the LU marker's
        angle over the segment's length; the body's heading is known from many frames), the
        prior before a frame ``P- = (q T + sqrt((q T)^2 + 4 q T r)) / 2``, after it
        ``P+ = P- r / (P- + r)``, and then walked on over the camera's latency, as the estimate
        is for now and its last frame is that old: ``sqrt(P+ + q latency)``.
        """
        sens = self.robot.sensors
        q = self.options.soft_curvature_sigma ** 2
        r = (sens.marker_angle_noise_rad / self.robot.geometry.segment_length_m) ** 2
        qt = q / (sens.camera_rate_hz * (1.0 - sens.camera_drop_probability))
        prior = 0.5 * (qt + math.sqrt(qt * qt + 4.0 * qt * r))
        post = prior * r / (prior + r) if prior + r > 0.0 else 0.0
        return math.sqrt(post + q * sens.camera_latency_s)

    # -- the filter ------------------------------------------------------------------------------

    def _propagate(self, x: np.ndarray, p: np.ndarray, mode: tuple[int, int] | None,
                   omega: np.ndarray, h: float,
                   soft: tuple[bool, bool]) -> tuple[np.ndarray, np.ndarray]:
        if h <= 0.0:
            return x, p
        q_noise = np.zeros((6, 6))
        f_x: np.ndarray | None = None  # None: the identity
        if mode is None or not omega.any():
            # nothing could move, or no encoder counted a step: the robot stood still (a
            # wheel's count errors telescope, so a step without counts adds no odometry error)
            x_next = x
        else:
            motion = self._motion.get(mode)
            if motion is None:
                motion = self._motion[mode] = BoundFunction(
                    _motion_function(self.robot, self.model, mode))
            scale = float(x[5])
            q_next, f_q, g = motion(x[:5], scale * omega, h)
            x_next = np.append(q_next, scale)
            f_x = np.eye(6)
            f_x[:5, :5] = f_q
            f_x[:5, 5] = g @ omega  # d q_next / d scale
            var_w = self._enc_sigma**2 + (self.options.wheel_slip_rel * np.asarray(omega))**2
            q_noise[:5, :5] += scale**2 * (g @ np.diag(var_w) @ g.T)
        for j in (0, 1):
            if soft[j]:
                q_noise[3 + j, 3 + j] += self.options.soft_curvature_sigma**2 * h
        p_next = (p if f_x is None else f_x @ p @ f_x.T) + q_noise
        return x_next, 0.5 * (p_next + p_next.T)

    def predict(self, mode: object, omega_rad_s: object, dt_s: float,
                soft: tuple[bool, bool]) -> None:
        """One control step: the wheels turned at ``omega_rad_s`` (the encoders) for ``dt_s``
        in ``mode`` (``None``: nothing could move), the segments estimated ``soft``."""
        if not self._history:
            raise InputError("ConfigurationEKF.predict before reset")
        sigma = None if mode is None else as_sigma(mode)
        omega = np.asarray(omega_rad_s, dtype=float)
        if omega.shape != (4,) or not np.all(np.isfinite(omega)):
            raise InputError(f"wheel speeds must be 4 finite numbers, got {omega!r}")
        last = self._history[-1]
        last.mode, last.omega, last.dt_s, last.soft = sigma, omega.copy(), float(dt_s), soft
        x, p = self._propagate(last.x, last.p, sigma, omega, float(dt_s), soft)
        self._history.append(_Step(last.t_s + float(dt_s), x, p))
        horizon = self._history[-1].t_s - self.options.history_s
        while len(self._history) > 2 and self._history[1].t_s < horizon:
            self._history.pop(0)

    def correct(self, frame: CameraFrame) -> bool:
        """Apply a camera frame at its capture time (module docstring); whether it was used."""
        hist = self._history
        if not hist:
            raise InputError("ConfigurationEKF.correct before reset")
        times = [st.t_s for st in hist]
        t_c = float(frame.capture_s)
        if t_c > times[-1] + 1e-9:
            raise InputError(f"a frame captured after the filter's time ({t_c:g} s after "
                             f"{times[-1]:g} s): frames must be given once they have arrived")
        if t_c < times[0]:
            self.stale_frames += 1
            return False
        i = max(0, bisect.bisect_right(times, t_c + 1e-12) - 1)
        base = hist[i]
        x, p = self._propagate(base.x, base.p, base.mode, base.omega, t_c - base.t_s,
                               base.soft)
        x, p = self._update(x, p, frame)
        if t_c - base.t_s > 1e-12 and i + 1 < len(hist):
            # split step i at the capture: the corrected state starts the step's rest
            rest = _Step(t_c, x, p, base.mode, base.omega, base.t_s + base.dt_s - t_c,
                         base.soft)
            base.dt_s = t_c - base.t_s
            hist.insert(i + 1, rest)
            i += 1
        else:
            base.x, base.p = x, p
        for k in range(i, len(hist) - 1):  # forward again through the stored steps
            st = hist[k]
            hist[k + 1].x, hist[k + 1].p = self._propagate(st.x, st.p, st.mode, st.omega,
                                                           st.dt_s, st.soft)
        self.frames_used += 1
        return True

    def _update(self, x: np.ndarray, p: np.ndarray,
                frame: CameraFrame) -> tuple[np.ndarray, np.ndarray]:
        """The Kalman update with the stacked marker poses (Joseph form)."""
        z = np.asarray(frame.markers, dtype=float).ravel()
        z_hat, h5 = self._markers(x[:5])
        h = np.zeros((9, 6))
        h[:, :5] = h5  # the markers do not see the wheel scale
        innov = z - z_hat
        for r in _ANGLE_ROWS:
            innov[r] = wrap_angle(innov[r])
        s = h @ p @ h.T + self._r
        gain = np.linalg.solve(s, h @ p).T
        x = x + gain @ innov
        ikh = np.eye(6) - gain @ h
        p = ikh @ p @ ikh.T + gain @ self._r @ gain.T
        return x, 0.5 * (p + p.T)
